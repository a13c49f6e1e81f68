"""Executors: how the per-block stages run over chunks of blocks.

An executor is one function ``run(fn, chunks, workers, progress) -> list`` that applies ``fn``
to every chunk and returns the results in chunk order, calling ``progress(done_chunks)`` after
each. Every executor gives the same result; they differ only in where the work runs. A later
issue adds Ray here.

A process pool never outlives its run: an interrupt (``KeyboardInterrupt``) or any other
exception in the parent kills its workers at once (running chunks are not waited for) before it
propagates, and each worker watches the process that started it and exits within about
:data:`PARENT_POLL_SECONDS` once that process is gone (killed with SIGKILL, say). Workers ignore
SIGINT: the parent alone decides to stop, so a Ctrl-C sent to the whole process group and an
interrupt sent to the parent alone (Jupyter, an IDE) end the same way.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Literal

from .errors import OptionError

__all__ = ["Executor", "EXECUTORS", "get_executor", "run_serial", "run_process", "Pending", "start"]

Executor = Literal["serial", "process"]
Run = Callable[[Callable[[Any], Any], Sequence[Any], int, Callable[[int], None] | None], list]


def run_serial(fn, chunks, workers: int = 1, progress=None) -> list:
    """Every chunk in this process, in order."""
    out = []
    for k, chunk in enumerate(chunks):
        out.append(fn(chunk))
        if progress:
            progress(k + 1)
    return out


#: below this many chunks a process pool costs more to start than it saves
POOL_MIN_CHUNKS = 2


#: a pool worker checks this often (seconds) that the process that started it is still there
PARENT_POLL_SECONDS = 0.25
#: a worker told to stop (SIGTERM) is given this long (seconds) before it is killed
STOP_GRACE_SECONDS = 1.0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # there, but someone else's: not ours any more
        return True
    return True


def _watch_parent(parent: int) -> None:
    """Worker thread: end the worker once ``parent`` is gone.

    The worker is re-parented when the process that forked it dies (its parent pid changes),
    whatever the start method; ``parent`` (the process that made the pool) covers a parent
    that died before this thread started."""
    ppid = os.getppid()
    while True:
        if os.getppid() != ppid or not _alive(parent):
            os._exit(1)  # no one will read a result: leave at once, no clean-up to run
        time.sleep(PARENT_POLL_SECONDS)


def _init_worker(parent: int) -> None:
    """Pool worker set-up: SIGINT ignored (the parent decides), SIGTERM back to its default
    (a CLI parent's handler is inherited through fork), and a thread that ends the worker when
    ``parent`` dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    threading.Thread(target=_watch_parent, args=(parent,), name="dmsh_cad-watch-parent", daemon=True).start()


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop ``pool`` now: pending chunks cancelled, workers terminated (killed when they do not
    stop within :data:`STOP_GRACE_SECONDS`) and reaped; running chunks are not waited for."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        p.terminate()
    deadline = time.monotonic() + STOP_GRACE_SECONDS
    for p in processes:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.exitcode is None:
            p.kill()
            p.join()


def run_process(fn, chunks, workers: int = 1, progress=None) -> list:
    """Chunks in a pool of ``workers`` processes (``fn`` and the chunks must pickle); serial
    where one worker is asked for or there are too few chunks to share.

    An exception in this process while the chunks run (``KeyboardInterrupt`` included) stops
    the pool at once and propagates; no worker is left behind (see the module's docstring)."""
    if workers <= 1 or len(chunks) < POOL_MIN_CHUNKS:
        return run_serial(fn, chunks, workers, progress)
    out = []
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_worker, initargs=(os.getpid(),))
    try:
        for r in pool.map(fn, chunks):
            out.append(r)
            if progress:
                progress(len(out))
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown()
    return out


#: executor name -> run function
EXECUTORS: dict[str, Run] = {"serial": run_serial, "process": run_process}


def get_executor(name: str) -> Run:
    """The run function of an executor, or OptionError naming the known ones."""
    try:
        return EXECUTORS[name]
    except KeyError:
        raise OptionError(f"unknown executor {name!r}: use {', '.join(EXECUTORS)}") from None


class Pending:
    """Chunks started now whose results are taken later, some or all (:func:`start`): with a
    pool they run in its workers while this process goes on; serially each runs when it is
    first taken, and a chunk never taken never runs. :meth:`close` stops what is still running
    (the pool as :func:`run_process` stops it on an exception); use it in a ``finally``."""

    def __init__(self, fn, chunks: Sequence[Any], pool: ProcessPoolExecutor | None = None) -> None:
        self._fn, self._chunks, self._pool = fn, list(chunks), pool
        self._futures = [pool.submit(fn, c) for c in self._chunks] if pool is not None else None
        self._done: dict[int, Any] = {}

    def take(self, k: int) -> Any:
        """The result of chunk ``k`` (waiting for it); an exception in it propagates."""
        if k not in self._done:
            if self._futures is None:
                self._done[k] = self._fn(self._chunks[k])
            else:
                try:
                    self._done[k] = self._futures[k].result()
                except BaseException:
                    self.close()
                    raise
        return self._done[k]

    def close(self) -> None:
        """Stop the chunks not taken (none run after this) and the pool's workers."""
        if self._pool is not None:
            _stop_pool(self._pool)
            self._pool = None


def start(name: str, fn, chunks: Sequence[Any], workers: int = 1) -> Pending:
    """Start ``fn`` on every chunk with the executor ``name`` and return at once: a
    :class:`Pending` (for "process" with two or more workers, a pool of at most one worker per
    chunk; else serial and lazy). OptionError for an unknown executor."""
    get_executor(name)
    if name != "process" or workers <= 1 or not chunks:
        return Pending(fn, chunks)
    pool = ProcessPoolExecutor(max_workers=min(workers, len(chunks)), initializer=_init_worker, initargs=(os.getpid(),))
    try:
        return Pending(fn, chunks, pool)
    except BaseException:
        _stop_pool(pool)
        raise
