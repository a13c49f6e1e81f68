"""Executors: how the per-block stages run over chunks of blocks.

An executor is one function ``run(fn, chunks, workers, progress) -> list`` that applies ``fn``
to every chunk and returns the results in chunk order, calling ``progress(done_chunks)`` after
each. Every executor gives the same result; they differ only in where the work runs:
``"serial"`` in this process, ``"process"`` a pool of this machine's cores, ``"ray"`` the tasks
of a Ray cluster (a local instance started on first use, or the cluster of
:func:`ray_session`'s ``address``; ``pip install "dmsh-cad[ray]"``).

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

from .errors import DependencyMissing, ExecutorError, OptionError

__all__ = ["Executor", "EXECUTORS", "get_executor", "run_serial", "run_process", "run_ray", "ray_session", "Pending", "start"]

Executor = Literal["serial", "process", "ray"]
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


#: a Ray task whose worker dies (its process killed, its node lost) is run again this many times
RAY_RETRIES = 3
#: how often (seconds) a wait on Ray tasks wakes up, so that an interrupt is seen
RAY_POLL_SECONDS = 0.5


def ray_session(address: str | None = None, workers: int | None = None):
    """The ``ray`` module, connected: to the cluster at ``address`` (``"auto"``, ``"ray://host:10001"``
    or a head node's ``host:6379``), else a local instance of ``workers`` CPUs (default: all)
    started once per process and kept for the next mesh. A Ray already initialised by the
    caller is used as it is.

    Raises:
        DependencyMissing: Ray is not installed.
        ExecutorError: the cluster cannot be reached or the local instance does not start.
    """
    try:
        import ray
    except ImportError:
        raise DependencyMissing('executor="ray" needs Ray: pip install "dmsh-cad[ray]"') from None
    if not ray.is_initialized():
        opts = {"include_dashboard": False, "log_to_driver": False, "ignore_reinit_error": True}
        try:
            if address:
                ray.init(address=address, **opts)
            else:
                ray.init(num_cpus=workers, **opts)
        except Exception as exc:  # ConnectionError, RuntimeError, ValueError: said in one line
            where = f"the Ray cluster at {address!r}" if address else "a local Ray instance"
            raise ExecutorError(f"cannot start or reach {where}: {type(exc).__name__}: {exc}") from exc
    return ray


_RAY_REMOTES: dict[Any, Any] = {}


def _remote(ray, fn):
    """``fn`` as a Ray task (made once per function): one CPU, run again on a worker's death."""
    if fn not in _RAY_REMOTES:
        _RAY_REMOTES[fn] = ray.remote(num_cpus=1, max_retries=RAY_RETRIES)(fn)
    return _RAY_REMOTES[fn]


def _ray_result(ray, ref):
    """``ray.get(ref)``: the task's own exception raised as it was, a dead worker (after its
    retries) or a lost object as an ExecutorError."""
    from ray import exceptions as rex

    try:
        return ray.get(ref)
    except rex.RayTaskError as exc:  # fn raised: raise what it raised
        cause = exc.as_instanceof_cause()
        raise (cause.cause if getattr(cause, "cause", None) is not None else cause) from None
    except (rex.WorkerCrashedError, rex.NodeDiedError, rex.ObjectLostError, rex.RaySystemError) as exc:
        raise ExecutorError(
            f"a Ray worker died while meshing and kept dying after {RAY_RETRIES} retries: {type(exc).__name__}"
        ) from exc


def _ray_cancel(ray, refs) -> None:
    for r in refs:
        try:
            ray.cancel(r, force=True)
        except Exception:  # finished or gone already
            pass


def run_ray(fn, chunks, workers: int = 1, progress=None) -> list:
    """Chunks as the tasks of a Ray cluster (:func:`ray_session`: the one connected, else a
    local instance of ``workers`` CPUs), results in chunk order; ``progress`` is told how many
    have finished as they finish. A task whose worker dies is run again
    (:data:`RAY_RETRIES` times), then the run fails with an ExecutorError; an exception here
    (``KeyboardInterrupt`` included) cancels the tasks not finished."""
    if not chunks:
        return []
    ray = ray_session(None, workers)
    remote = _remote(ray, fn)
    refs = [remote.remote(c) for c in chunks]
    slot = {r: k for k, r in enumerate(refs)}
    out: list = [None] * len(refs)
    left = list(refs)
    try:
        while left:
            ready, left = ray.wait(left, num_returns=1, timeout=RAY_POLL_SECONDS)
            for r in ready:
                out[slot[r]] = _ray_result(ray, r)
                if progress:
                    progress(len(refs) - len(left))
    except BaseException:
        _ray_cancel(ray, left)
        raise
    return out


#: executor name -> run function
EXECUTORS: dict[str, Run] = {"serial": run_serial, "process": run_process, "ray": run_ray}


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

    def __init__(self, fn, chunks: Sequence[Any], pool: ProcessPoolExecutor | None = None, ray=None) -> None:
        self._fn, self._chunks, self._pool, self._ray = fn, list(chunks), pool, ray
        self._futures = [pool.submit(fn, c) for c in self._chunks] if pool is not None else None
        self._refs = [_remote(ray, fn).remote(c) for c in self._chunks] if ray is not None else None
        self._done: dict[int, Any] = {}

    def take(self, k: int) -> Any:
        """The result of chunk ``k`` (waiting for it); an exception in it propagates."""
        if k not in self._done:
            if self._refs is not None:
                try:
                    self._done[k] = _ray_result(self._ray, self._refs[k])
                except BaseException:
                    self.close()
                    raise
            elif self._futures is None:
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
        if self._refs is not None:
            _ray_cancel(self._ray, [r for k, r in enumerate(self._refs) if k not in self._done])
            self._refs = None
            self._chunks = []


def start(name: str, fn, chunks: Sequence[Any], workers: int = 1) -> Pending:
    """Start ``fn`` on every chunk with the executor ``name`` and return at once: a
    :class:`Pending` (for "process" with two or more workers, a pool of at most one worker per
    chunk; else serial and lazy). OptionError for an unknown executor."""
    get_executor(name)
    if name == "ray" and chunks:
        return Pending(fn, chunks, ray=ray_session(None, workers))
    if name != "process" or workers <= 1 or not chunks:
        return Pending(fn, chunks)
    pool = ProcessPoolExecutor(max_workers=min(workers, len(chunks)), initializer=_init_worker, initargs=(os.getpid(),))
    try:
        return Pending(fn, chunks, pool)
    except BaseException:
        _stop_pool(pool)
        raise
