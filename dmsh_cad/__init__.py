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


def __getattr__(name):
    # the surface pipeline pulls in OCP: load it on first use only
    if name in ("mesh_step", "mesh_shape"):
        from . import surface

        return getattr(surface, name)
    raise AttributeError(f"module 'dmsh_cad' has no attribute {name!r}")

__all__ = [
    "mesh_polygon",
    "mesh_step",
    "mesh_shape",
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
