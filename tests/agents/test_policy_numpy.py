"""The meshing agent's numpy copy (agents/weights/mesher.npz): the same actor as mesher.pt, read
without torch, and never used when it was exported from another .pt."""

import shutil
import subprocess
import sys

import numpy as np
import pytest

from agents.mesher import policy as pol

pytestmark = pytest.mark.skipif(not pol.WEIGHTS.exists(), reason="no shipped meshing agent")


def _same(p: pol.MesherPolicy, q: pol.MesherPolicy) -> bool:
    pairs = [*zip(p.layers, q.layers), (p.logits, q.logits), *((p.heads[k], q.heads[k]) for k in q.heads)]
    return p.heads.keys() == q.heads.keys() and p.param_dims == q.param_dims and all(
        np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in pairs
    )


def test_shipped_numpy_copy_is_the_shipped_actor():
    assert pol._numpy_copy_matches(pol.WEIGHTS, pol.NUMPY_WEIGHTS), "run: python -m agents.mesher.policy"
    assert _same(pol.MesherPolicy.load(pol.NUMPY_WEIGHTS), pol.MesherPolicy.load(pol.WEIGHTS))


def test_export_round_trip_and_a_stale_copy_is_refused(tmp_path):
    pt = tmp_path / "a.pt"
    shutil.copy(pol.WEIGHTS, pt)
    npz = pol.export_numpy(pt)
    assert npz == tmp_path / "a.npz" and pol._numpy_copy_matches(pt, npz)
    assert _same(pol.MesherPolicy.load(npz), pol.MesherPolicy.load(pt))
    obs = np.random.default_rng(0).normal(size=(5, pol.MesherPolicy.load(pt).layers[0][0].shape[0]))
    mask = np.ones((5, 2), dtype=bool)
    k1, z1 = pol.MesherPolicy.load(npz).act(obs, mask)
    k2, z2 = pol.MesherPolicy.load(pt).act(obs, mask)
    assert np.array_equal(k1, k2) and np.array_equal(z1, z2)
    pt.write_bytes(pt.read_bytes() + b"\0")  # another .pt now: the copy no longer matches
    assert not pol._numpy_copy_matches(pt, npz)
    assert not list(tmp_path.glob("*.tmp*"))


def test_meshing_with_the_agent_does_not_import_torch():
    code = (
        "import sys, numpy as np\n"
        "from dmsh_cad.planar import mesh_region_agent\n"
        "t = np.linspace(0, 2 * np.pi, 24, endpoint=False)\n"
        "p = np.c_[np.cos(t), np.sin(t)]\n"
        "P, Q = mesh_region_agent(p, [np.arange(24)])\n"
        "assert len(Q) > 0\n"
        "print('torch' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
