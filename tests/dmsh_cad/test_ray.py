"""The Ray executor on a real local Ray instance of 2 CPUs: the same mesh as "process" and
"serial" bit for bit, a worker that dies is retried, one that keeps dying is an ExecutorError."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("cadquery")
import dmsh_cad  # noqa: E402
from dmsh_cad import OptionError  # noqa: E402
from dmsh_cad.errors import ExecutorError  # noqa: E402
from dmsh_cad.executors import RAY_RETRIES, run_ray, start  # noqa: E402

pytestmark = pytest.mark.occ
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def local_ray():
    if ray.is_initialized():
        ray.shutdown()
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    except Exception as exc:  # the machine, not our code (no /dev/shm, no sockets): as a missing ccx
        pytest.skip(f"a local Ray instance does not start on this machine: {type(exc).__name__}: {exc}")
    yield ray
    ray.shutdown()


@pytest.mark.parametrize("name", ["bracket.step", "trimesh_base_interface.step"])
def test_ray_gives_the_same_mesh_bit_for_bit(local_ray, name):
    path = ROOT / "samples/step" / name
    if not path.exists():
        pytest.skip(f"{name} is not among the samples")
    meshes = {ex: dmsh_cad.mesh_step(path, executor=ex, workers=2) for ex in ("ray", "process")}
    meshes["serial"] = dmsh_cad.mesh_step(path, executor="serial")
    ref = meshes["ray"]
    for ex, m in meshes.items():
        assert np.array_equal(m.points, ref.points) and np.array_equal(m.quads, ref.quads), ex
        assert np.array_equal(m.face_ids, ref.face_ids), ex


def test_a_worker_that_dies_is_retried(local_ray, tmp_path):
    def die_once(chunk):
        marker = Path(chunk["dir"]) / f"died-{chunk['k']}"
        if chunk["k"] == 1 and not marker.exists():
            marker.write_text("")
            os._exit(1)  # the worker process is gone, as if killed
        return chunk["k"] * 10

    chunks = [{"dir": str(tmp_path), "k": k} for k in range(4)]
    seen = []
    assert run_ray(die_once, chunks, 2, seen.append) == [0, 10, 20, 30]
    assert (tmp_path / "died-1").exists() and seen[-1] == 4


def test_a_worker_that_keeps_dying_is_an_executor_error(local_ray):
    def always_die(chunk):
        os._exit(1)

    with pytest.raises(ExecutorError, match=f"after {RAY_RETRIES} retries"):
        run_ray(always_die, [0, 1], 2)


def test_a_task_error_is_raised_as_itself(local_ray):
    def fails(chunk):
        raise dmsh_cad.MeshingError(f"block {chunk} cannot be meshed")

    with pytest.raises(dmsh_cad.MeshingError, match="block 0"):
        run_ray(fails, [0], 2)
    pending = start("ray", fails, [3], 2)
    with pytest.raises(dmsh_cad.MeshingError, match="block 3"):
        pending.take(0)
    pending.close()


def test_ray_options_are_checked_before_loading():
    with pytest.raises(OptionError, match="ray_address"):
        dmsh_cad.mesh_step(ROOT / "samples/step/bracket.step", ray_address="auto")
    with pytest.raises(OptionError, match="executor"):
        dmsh_cad.mesh_step(ROOT / "samples/step/bracket.step", executor="dask")


def test_cli_ray(local_ray, tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "dmsh_cad", "mesh", str(ROOT / "samples/step/bracket.step"), "--executor", "ray",
         "--workers", "2", "-o", str(tmp_path / "b.vtu")],
        capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    bad = subprocess.run(
        [sys.executable, "-m", "dmsh_cad", "mesh", str(ROOT / "samples/step/bracket.step"), "--ray-address", "auto"],
        capture_output=True, text=True, timeout=600,
    )
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "--executor ray" in bad.stderr
