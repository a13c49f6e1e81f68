"""dmsh-cad: all-quadrilateral meshes of planar regions and CAD models.

>>> import dmsh_cad
>>> mesh = dmsh_cad.mesh_polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], size=0.25)
>>> mesh.quality()["min"] > 0.2
True
"""

from .errors import DependencyMissing, DmshError, GeometryError, MeshingError, OptionError

_LAZY = {
    "read": "io",
    "read_domain": "io",
    "QuadMesh": "mesh",
    "mesh_polygon": "planar",
    "mesh_step": "surface",  # pulls in OCP
    "mesh_shape": "surface",
}


def __getattr__(name):
    # modules load on first use: ``import dmsh_cad`` and the CLI's start stay light, and an
    # interrupt while they load reaches the CLI's handler rather than the interpreter's
    if (module := _LAZY.get(name)) is not None:
        from importlib import import_module

        return getattr(import_module(f".{module}", __name__), name)
    raise AttributeError(f"module 'dmsh_cad' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)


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
