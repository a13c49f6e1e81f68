"""Meshes pinned bit for bit: a refactor of the pipeline must reproduce them exactly.

The hashes were made on commit 4b07cbb (before the surface pipeline was split into stages) and
moved on 2026-12-16 by the fallback's vectorised node optimisation and turn-aware parity paths
(bracket 3440 -> 3438 quads, the bearing shaft 1628 -> 1622; the cylinder has no fallback face),
and again on 2026-12-16 by the fallback's patch repair (base_interface 19438 -> 19472 quads, the
same minimum 0.377, mean 0.942 and irregular share 0.170; the others unchanged), and on
2026-12-17 by the fallback's coarse clean-up (``decompose="none"``: bracket 3438 -> 3113 quads,
min 0.590 -> 0.571, mean 0.926 -> 0.934, irregular 0.190 -> 0.108; base_interface 19472 ->
16908, 0.377 -> 0.698, 0.942 -> 0.960, 0.170 -> 0.055; the bearing shaft 1622 -> 1604, 0.308 ->
0.511, 0.964 -> 0.965, 0.087 -> 0.078). The cylinder (mapped faces only) moved that day without
a change of its mesh's method: a fresh install of the dependencies gives its points other last
bits (the hashes hold for one install; a new resolution of numpy or OCP can move them all).
On 2026-12-22 a fresh install (numpy 2.4.6, scipy 1.17.1, shapely 2.2.0, OCP 7.9.3.1.1) gave all
four meshes the same quads and quality with other last bits in their points, and the pins failed
in a fresh clone: a pin is now the quads exactly (their SHA-256) and the points within a tolerance
of a fixed weighted sum (:func:`points_print`), which last-bit noise cannot move and any node that
moves by more than about 1e-9 of the part's size does.
On 2026-12-22 (b) the polish of the unstructured blocks (:func:`dmsh_cad.planar.polish`) moved
every node that is free to move: quads the same, points moved; ``decompose="none"``, minimum and
mean before -> after: bracket 0.571 -> 0.590, 0.934 -> 0.941; cylinder (mapped) 0.861 -> 0.866,
0.991 -> 0.992; base_interface 0.698 -> 0.703, 0.960 -> 0.963; the bearing shaft 0.511 and 0.965
both (its worst face's polish undone by the lift). The same day showed a pin that holds on one
CPU and not on another: on an AMD EPYC without AVX-512 (numpy's X86_V3 kernels) base_interface's
fallback mesh has 16908 quads of another topology (same count, minimum and mean to three digits)
than on the machine with AVX-512 where its pin was made; the other three are the same on both.
Its pin holds exactly where the CPU matches (:data:`PIN_CPU`); elsewhere its quad count and
quality are checked to a tolerance.
On 2026-12-22 (c) the smoothing across face edges (:mod:`dmsh_cad.slide`: nodes of CAD edges
slide along their curves, the face nodes beside them move on their surfaces) moved the points
again, the quads the same (with the pass off, ``slide.SLIDE_SWEEPS = 0``, all four pins held as
they were); ``decompose="none"``, minimum and mean before -> after: bracket 0.590 -> 0.597,
0.941 -> 0.945; cylinder 0.866 and 0.992 both; base_interface 0.703 both, 0.963 -> 0.964; the
bearing shaft 0.511 -> 0.604, 0.965 -> 0.970. Made on the AMD EPYC without AVX-512.
On 2026-12-22 (d) the cavity remeshing of the fallback's and the agent's blocks
(:mod:`dmsh_cad.regularize`) changed the quads of every mesh with such a block (with
``planar.REGULARIZE_METHODS = ()`` all four pins held as they were); ``decompose="none"``, quads,
minimum, mean and irregular share before -> after: bracket 3113 -> 3009, 0.597 both, 0.945 ->
0.952, 0.108 -> 0.064; cylinder unchanged (mapped faces only); base_interface 16908 -> 16766,
0.703 both, 0.964 -> 0.965, 0.055 -> 0.041; the bearing shaft 1604 -> 1588, 0.604 both, 0.970 ->
0.977, 0.078 -> 0.054. Made on the AMD EPYC without AVX-512. The same day (e) its star patches
got the full smoothing wherever the cheap sweeps leave a quad under 0.85 (was 0.5): bracket
3009 -> 3029 quads, minimum 0.597 -> 0.663, mean 0.952 -> 0.954, irregular 0.064 -> 0.063;
base_interface 16766 -> 16512, 0.703 both, 0.965 -> 0.966, 0.041 -> 0.036; the shaft 1588 ->
1586, 0.604 and 0.977 both, 0.054 -> 0.052.
On 2026-12-22 (f) a new meshing agent (``agents/weights/mesher.pt``, phase 2 with the
area-weighted reward) changed the quads of the meshes with agent blocks; ``decompose="none"``,
quads, minimum, mean and irregular share before -> after: bracket 3029 -> 3025, 0.663, 0.954 and
0.063 all three the same; cylinder unchanged; base_interface 16512 -> 16528, 0.703 both, 0.966 ->
0.967, 0.036 both; the shaft 1586 -> 1540, 0.604 both, 0.977 -> 0.978, 0.052 -> 0.051.
A change that alters meshes on purpose moves the pin, with a before/after table in its commit.
``decompose="none"`` is the pipeline without the decompose and intervals stages (the T-join
parity, no cuts, no submapping): it still reproduces these meshes exactly.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("OCP")
import dmsh_cad  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]

PINNED = {
    "samples/step/bracket.step": (3025, "d4ee4c60e6fb8c9e", (-179.307623, -58.592934, -267.830692)),
    "samples/step/trimesh_base_interface.step": (16528, "b17b3d20c40b139b", (-13375.509756, -5647.433250, 45.154334)),
    "samples/step/cylinder.step": (994, "4d3ae5ac5b3ab108", (-32.834975, 6.124672, 5.743363)),
    "tests/data/mechanism_assembly_support_bearing_shaft.stp": (1540, "4a665b5b60ade8ba", (142.794564, -407.818128, -46.923150)),
}
#: the pins whose topology depends on the CPU's vector kernels: where the CPU made them (AVX-512
#: or not, :func:`has_avx512`) and, elsewhere, their minimum and mean scaled Jacobian (checked
#: to 0.005) and quad count (to 1%)
PIN_CPU = {"samples/step/trimesh_base_interface.step": (False, 0.703, 0.967)}


def has_avx512() -> bool:
    """Whether this CPU has AVX-512 (numpy then takes other kernels for some functions)."""
    try:
        return "avx512f" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


def quads_hash(mesh) -> str:
    """First 16 hex digits of the SHA-256 of the quads' bytes (int64): the topology, exactly."""
    return hashlib.sha256(np.ascontiguousarray(mesh.quads, dtype=np.int64).tobytes()).hexdigest()[:16]


def points_print(points: np.ndarray) -> np.ndarray:
    """``(3,)`` the points summed with weights ``cos(0.7071 i)``: a node moved by ``d`` moves it
    by up to ``d``, the rounding of a fresh install by far less than :data:`PRINT_TOL`."""
    return np.cos(np.arange(len(points)) * 0.7071) @ np.asarray(points, dtype=float)


#: how far the points' print may differ from the pin (the pins are rounded to 1e-6; a fresh
#: install's last bits move it by about 1e-10)
PRINT_TOL = 2e-6


def test_the_print_sees_one_node_move():
    """The print is no test that cannot fail: one node moved by 1e-5 moves it past the tolerance."""
    rng = np.random.default_rng(0)
    pts = rng.random((1000, 3)) * 100
    moved = pts.copy()
    moved[417, 1] += 1e-5
    assert np.abs(points_print(moved) - points_print(pts)).max() > PRINT_TOL
    assert np.abs(points_print(pts * (1 + 1e-15)) - points_print(pts)).max() < PRINT_TOL


@pytest.mark.occ
@pytest.mark.parametrize("path", sorted(PINNED))
def test_mesh_is_pinned(path):
    quads, digest, pr = PINNED[path]
    mesh = dmsh_cad.mesh_step(ROOT / path, workers=1, decompose="none")
    if path in PIN_CPU and PIN_CPU[path][0] != has_avx512():
        _, lo, mean = PIN_CPU[path]
        q = mesh.quality()
        assert abs(len(mesh.quads) - quads) <= 0.01 * quads
        assert q["min"] == pytest.approx(lo, abs=0.005) and q["mean"] == pytest.approx(mean, abs=0.005)
        return
    assert len(mesh.quads) == quads
    assert quads_hash(mesh) == digest
    np.testing.assert_allclose(points_print(mesh.points), pr, rtol=0, atol=PRINT_TOL)
