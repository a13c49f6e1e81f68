"""The mesh stage's scheduling: which blocks share a chunk, and when a pool is worth starting."""

import os
from types import SimpleNamespace

import numpy as np
import pytest

from dmsh_cad import executors, meshing
from dmsh_cad.meshing import CHUNK_MAX, CHUNK_SERIAL, chunk_order, mesh_blocks


def test_one_worker_keeps_the_block_order():
    assert chunk_order([5] * 40, 1) == [list(range(k, min(k + CHUNK_SERIAL, 40))) for k in range(0, 40, CHUNK_SERIAL)]


@pytest.mark.parametrize("workers", [2, 4])
def test_several_workers_get_the_largest_blocks_first(workers):
    rng = np.random.default_rng(1)
    sizes = [int(s) for s in rng.integers(8, 60, 200)] + [544, 404]
    groups = chunk_order(sizes, workers)
    flat = [i for g in groups for i in g]
    assert sorted(flat) == list(range(len(sizes)))  # every block once
    assert groups[0] == [200] and groups[1] == [201]  # the two large faces alone, first
    assert all(len(g) <= CHUNK_MAX for g in groups)
    assert [sizes[i] for i in flat] == sorted(sizes, reverse=True)  # longest first


def _square(n):
    t = np.linspace(0, 4, 4 * n, endpoint=False)
    side, f = np.floor(t).astype(int), t % 1
    pts = np.select(
        [side[:, None] == k for k in range(4)],
        [np.c_[f, 0 * f], np.c_[1 + 0 * f, f], np.c_[1 - f, 1 + 0 * f], np.c_[0 * f, 1 - f]],
    )
    return SimpleNamespace(points=pts, loops=(np.arange(len(pts)),), corner_types=None, frame="uv")


@pytest.mark.parametrize("n, pool", [(5, False), (80, True)])
def test_few_large_blocks_still_go_to_the_pool(monkeypatch, n, pool):
    """Two small blocks are meshed here, without asking the executor (a Ray cluster or a pool
    would cost more to reach than they take); two large ones (faces "auto" meshes whole again)
    go to the executor with both workers: 2.5 s each on nist_ctc01, serial before."""
    seen = []

    def spy(fn, chunks, workers, progress=None):
        seen.append(workers)
        return executors.run_serial(fn, chunks, workers, progress)

    monkeypatch.setitem(executors.EXECUTORS, "spy", spy)
    out = mesh_blocks([_square(n), _square(n)], ["mapped"], workers=2, executor="spy")
    assert all(xy is not None for xy, _q, _i in out)
    assert seen == ([2] if pool else [])
    assert (2 * 4 * n > meshing.SERIAL_MAX_POINTS) == pool


def _count(chunk):
    _count.calls.append(chunk)
    return chunk * 2


def test_serial_pending_runs_only_what_is_taken():
    _count.calls = []
    p = executors.start("serial", _count, [1, 2, 3])
    assert p.take(1) == 4 and p.take(1) == 4
    p.close()
    assert _count.calls == [2]  # chunks 0 and 2 never ran


def _slow(x):
    import time

    time.sleep(x)
    return x


@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="needs Linux /proc")
def test_process_pending_runs_beside_this_process_and_close_stops_the_rest():
    import time

    t = time.monotonic()
    p = executors.start("process", _slow, [0.0, 30.0], workers=2)
    assert p.take(0) == 0.0
    pids = [w.pid for w in p._pool._processes.values()]
    p.close()  # the 30 s chunk is stopped, not waited for
    assert time.monotonic() - t < 15
    # gone, by the kernel's word: multiprocessing's own is_alive() can still say True for a
    # worker the pool's manager thread reaped first (its waitpid then fails in ours)
    assert len(pids) == 2 and not [q for q in pids if _running(q)]


def _running(pid: int) -> bool:
    """Whether ``pid`` is a process that has not exited (Linux /proc; a zombie has exited)."""
    try:
        text = open(f"/proc/{pid}/stat").read()
    except OSError:
        return False
    return text[text.rindex(")") + 2] not in "ZX"


def test_pending_blocks_give_the_meshes_mesh_blocks_gives():
    started, later = _square(6), _square(4)
    ref = mesh_blocks([started, later], ["mapped"], workers=1)
    spare = meshing.PendingBlocks([started], ["mapped"], workers=2)
    try:
        got = spare.results([later, started])  # one started in the pool, one meshed here
    finally:
        spare.close()
    for (xa, qa, _), (xb, qb, _) in zip(got, ref[::-1]):
        np.testing.assert_array_equal(xa, xb)
        np.testing.assert_array_equal(qa, qb)
