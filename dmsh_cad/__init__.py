"""dmsh-cad: all-quadrilateral meshes of planar regions and CAD models.

>>> import dmsh_cad
>>> mesh = dmsh_cad.mesh_polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], size=0.25)
>>> mesh.quality()["min"] > 0.2
True
"""

from .errors import DependencyMissing, DmshError, GeometryError, MeshingError, OptionError
from .io import read, read_domain
from .mesh import QuadMesh
from .planar import mesh_polygon

__all__ = [
    "mesh_polygon",
    "QuadMesh",
    "read",
    "read_domain",
    "DmshError",
    "GeometryError",
    "MeshingError",
    "DependencyMissing",
    "OptionError",
]
__version__ = "0.1.0"
