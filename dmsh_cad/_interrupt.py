"""Whether SIGINT arrived: a flag the command line reads after an exception.

An extension module interrupted in its import does not always keep the ``KeyboardInterrupt`` in
the exception's chain: numpy, stopped while its C core loads, raises ``ImportError:
PyCapsule_Import could not import module "datetime"`` with no trace of the interrupt. The
handler here raises the interrupt as Python's default one does and also remembers that it came,
so the CLI can answer any exception that follows with exit 130 and one line. No imports beyond
the standard library: it is installed before anything heavy loads.
"""

from __future__ import annotations

import _signal  # the C module, loaded at the interpreter's start: ``signal`` builds enums (slow)

_received = False


def _handler(signum, frame) -> None:
    global _received
    _received = True
    raise KeyboardInterrupt


def install() -> object | None:
    """Install the recording SIGINT handler and clear the flag; the previous handler, or None
    when not in the main thread (signals are then the caller's business)."""
    global _received
    _received = False
    try:
        return _signal.signal(_signal.SIGINT, _handler)
    except ValueError:  # not the main thread
        return None


def restore(previous: object | None) -> None:
    """Put back the handler ``install`` replaced (nothing when it replaced none)."""
    if previous is not None:
        _signal.signal(_signal.SIGINT, previous)


def received() -> bool:
    """Whether SIGINT arrived since the last ``install``."""
    return _received
