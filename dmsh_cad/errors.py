"""The one error hierarchy of dmsh-cad."""

from __future__ import annotations

__all__ = ["DmshError", "GeometryError", "MeshingError", "DependencyMissing", "OptionError", "DisplayMissing", "ExecutorError"]


class DmshError(Exception):
    """Root of every error dmsh-cad raises on purpose."""


class GeometryError(DmshError, ValueError):
    """The input geometry is bad or unsupported (odd node total, self-intersection, ...)."""


class MeshingError(DmshError, RuntimeError):
    """A region could not be meshed by the method asked for."""


class DependencyMissing(DmshError, ImportError):
    """An optional extra is not installed; the message carries the ``pip install`` line."""


class OptionError(DmshError, ValueError):
    """An argument has a value the function does not accept (unknown method, size <= 0)."""


class DisplayMissing(DmshError, RuntimeError):
    """A window was asked for where there is no display; render off-screen instead."""


class ExecutorError(DmshError, RuntimeError):
    """The executor could not run the work: a Ray cluster that cannot be reached, a worker
    that died and kept dying after its retries."""
