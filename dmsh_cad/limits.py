"""Limits on what a run may make: the quad count, estimated before any heavy work."""

from __future__ import annotations

import numbers
from typing import Any

from .errors import OptionError

__all__ = ["MAX_QUADS", "check_max_quads", "check_quads"]

#: the most quads a mesh may have (about) before meshing is refused: ``max_quads=`` on the
#: entry points, ``--max-quads`` on the CLI, None for no limit
MAX_QUADS = 5_000_000


def check_quads(estimate: int, max_quads: int | None) -> None:
    """OptionError where ``estimate`` exceeds ``max_quads`` (None: no limit)."""
    if max_quads is not None and estimate > max_quads:
        raise OptionError(
            f"about {estimate:,} quads at this size, more than max_quads={max_quads:,}: "
            "use a larger size, or raise max_quads (--max-quads)"
        )


def check_max_quads(max_quads: Any) -> None:
    """OptionError unless ``max_quads`` is None or a whole number >= 1."""
    if max_quads is not None and (
        isinstance(max_quads, bool) or not isinstance(max_quads, numbers.Integral) or max_quads < 1
    ):
        raise OptionError(f"max_quads must be a whole number >= 1 or None, got {max_quads!r}")
