"""The mesh stage: every planar block meshed by the method registry, chunk by chunk.

A chunk of blocks is one task for an executor (:mod:`dmsh_cad.executors`); within a chunk the
agent plays all its blocks in one batch (:func:`dmsh_cad.planar.run_methods_many`). A block's
result does not depend on its chunk, so every executor and worker count gives the same mesh.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import numpy as np

from .blocks import Block
from .errors import MeshingError
from .executors import get_executor, start
from .planar import run_methods_many

__all__ = ["PlanarResult", "mesh_blocks", "mesh_chunk", "chunk_order", "PendingBlocks"]

#: per block ``(xy, quads, block_info)``, or ``(None, None, {"error": message})``
PlanarResult = tuple

#: a chunk holds at most this many blocks (each chunk is one task)
CHUNK_MAX = 32
#: with one worker, blocks go in chunks of this many (one agent batch each)
CHUNK_SERIAL = 16
#: at most this many blocks are meshed in this process whatever the executor ...
SERIAL_MAX_BLOCKS = 4
#: ... when they hold at most this many boundary points in all (two large faces meshed whole
#: again by "auto" took 2.5 s each on nist_ctc01: worth a pool of two)
SERIAL_MAX_POINTS = 400


def mesh_chunk(jobs: Sequence[tuple]) -> list[PlanarResult]:
    """Worker: mesh a chunk of planar regions ``(points, loops, order, corner_types)`` (all of
    one order), the agent's in one batch. Runs in a subprocess; numpy only.

    BLAS runs on one thread here (:func:`one_blas_thread`): the agent's products are small
    (a batch of at most 32 rows by 256), and a pool of workers each running BLAS's own
    threads on the same cores made them six times slower (2 cores, 2 workers: a batch of 16
    took 2.9 ms against 0.45 ms on one thread). Threads do not change BLAS's sums, so the
    meshes are the same."""
    order = jobs[0][2] if jobs else ()
    with one_blas_thread():
        outs = run_methods_many([(job[0], job[1]) for job in jobs], order, [job[3] for job in jobs], keep_unpolished=True)
    return [(None, None, {"error": str(r)}) if isinstance(r, MeshingError) else r for r in outs]


_CONTROLLER = None


def one_blas_thread():
    """A context in which numpy's BLAS (OpenBLAS, MKL) uses one thread (threadpoolctl; about
    0.1 ms to enter once its controller exists)."""
    global _CONTROLLER
    from threadpoolctl import ThreadpoolController

    if _CONTROLLER is None:
        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER.limit(limits=1, user_api="blas")


def mesh_blocks(
    blocks: Sequence[Block],
    order: Sequence[str],
    *,
    workers: int | None = None,
    executor: str = "process",
    progress: Callable[[int, int], None] | None = None,
) -> list[PlanarResult]:
    """Mesh every block with the methods of ``order`` (see :func:`run_methods_many`).

    Args:
        workers: processes (default: all cores; 1 = serial).
        executor: a name of :data:`dmsh_cad.executors.EXECUTORS`.
        progress: called as ``progress(blocks_done, blocks_total)`` after each chunk.

    Returns:
        Per block, in order, ``(xy, quads, info)`` or ``(None, None, {"error": ...})``.
    """
    run = get_executor(executor)
    if _small(blocks):  # a few small blocks: here, whatever the executor
        run = get_executor("serial")
    workers = _pool_size(blocks, workers)
    jobs = [block_job(b, order) for b in blocks]
    groups = chunk_order([len(b.points) for b in blocks], workers)
    ends = np.cumsum([len(g) for g in groups])
    tick = (lambda k: progress(int(ends[k - 1]), len(jobs))) if progress else None
    out: list = [None] * len(jobs)
    for g, res in zip(groups, run(mesh_chunk, [[jobs[i] for i in g] for g in groups], workers, tick)):
        for i, r in zip(g, res):
            out[i] = r
    return out


def block_job(block: Block, order: Sequence[str]) -> tuple:
    """The task of one block for :func:`mesh_chunk`."""
    return (block.points, list(block.loops), tuple(order), block.corner_types)


def _pool_size(blocks: Sequence[Block], workers: int | None) -> int:
    """The workers to mesh ``blocks`` with (default: all cores): one, in this process, for at
    most :data:`SERIAL_MAX_BLOCKS` blocks of at most :data:`SERIAL_MAX_POINTS` points in all."""
    workers = os.cpu_count() or 1 if workers is None else max(1, int(workers))
    return 1 if _small(blocks) else workers


def _small(blocks: Sequence[Block]) -> bool:
    return len(blocks) <= SERIAL_MAX_BLOCKS and sum(len(b.points) for b in blocks) <= SERIAL_MAX_POINTS


def chunk_order(sizes: Sequence[int], workers: int) -> list[list[int]]:
    """The blocks (by index) of each chunk, in the order the chunks are handed out.

    One worker: runs of :data:`CHUNK_SERIAL` in block order. More: the largest blocks first
    (cost taken as boundary points ** 1.5), each chunk filled up to a quarter of a worker's
    share of the cost and at most :data:`CHUNK_MAX` blocks, so that a large face is not left
    to run alone at the end while the other workers wait (longest first)."""
    n = len(sizes)
    if workers <= 1:
        return [list(range(k, min(k + CHUNK_SERIAL, n))) for k in range(0, n, CHUNK_SERIAL)]
    cost = np.asarray(sizes, dtype=float) ** 1.5
    budget = cost.sum() / (4 * workers)
    groups, cur, c = [], [], 0.0
    for i in np.argsort(-cost, kind="stable"):
        if cur and (c + cost[i] > budget or len(cur) >= CHUNK_MAX):
            groups.append(cur)
            cur, c = [], 0.0
        cur.append(int(i))
        c += cost[i]
    if cur:
        groups.append(cur)
    return groups


class PendingBlocks:
    """Blocks whose meshes may be wanted later (the whole-face alternatives "auto" compares
    with a cut face's blocks), started now, one block per chunk, largest first, in a pool
    while this process lifts the rest; serially, a block is meshed only when it is asked for.
    Call :meth:`close` when done (in a ``finally``): blocks never asked for are stopped."""

    def __init__(self, blocks: Sequence[Block], order: Sequence[str], *, workers: int | None = None, executor: str = "process") -> None:
        self._index = {id(b): k for k, b in enumerate(blocks)}
        rank = sorted(range(len(blocks)), key=lambda k: -len(blocks[k].points))
        self._slot = {k: j for j, k in enumerate(rank)}
        self._order, self._workers, self._executor = tuple(order), workers, executor
        # a few small faces: meshed here, and only those asked for, as mesh_blocks would
        self._pending = start("serial" if _small(blocks) else executor, mesh_chunk, [[block_job(blocks[k], order)] for k in rank], _pool_size(blocks, workers))

    def results(self, blocks: Sequence[Block]) -> list[PlanarResult]:
        """The planar results of ``blocks``, meshing here any that were not started."""
        out: list = [None] * len(blocks)
        rest = []
        for i, b in enumerate(blocks):
            k = self._index.get(id(b))
            if k is None:
                rest.append(i)
            else:
                out[i] = self._pending.take(self._slot[k])[0]
        if rest:
            for i, r in zip(rest, mesh_blocks([blocks[i] for i in rest], self._order, workers=self._workers, executor=self._executor)):
                out[i] = r
        return out

    def close(self) -> None:
        self._pending.close()
