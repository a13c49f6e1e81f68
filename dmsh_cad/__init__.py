"""dmsh-cad: all-quadrilateral meshes of planar regions and CAD models.

>>> import dmsh_cad
>>> mesh = dmsh_cad.mesh_polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], size=0.25)
>>> mesh.quality()["min"] > 0.2
True
"""

import sys as _sys

_argv = getattr(_sys, "orig_argv", [])
if "-m" in _argv and _argv[_argv.index("-m") + 1 : _argv.index("-m") + 2] == ["dmsh_cad"]:
    # ``python -m dmsh_cad``: from its first line on, an interrupt before the command line
    # takes over (it installs its own handler) ends the start at once, exit 130 and one line,
    # not a traceback from the middle of an import; ``import dmsh_cad`` leaves SIGINT alone
    import _signal

    def _interrupted_at_start(signum, frame):
        import os

        _sys.stderr.write("dmsh_cad: interrupted\n")
        _sys.stderr.flush()
        os._exit(130)

    _signal.signal(_signal.SIGINT, _interrupted_at_start)

from .errors import (  # noqa: E402
    DependencyMissing,
    DmshError,
    ExecutorError,
    GeometryError,
    MeshingError,
    OptionError,
)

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
    "ExecutorError",
]
__version__ = "0.1.0"
