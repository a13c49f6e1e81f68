"""A real thread (build123d's M6 countersunk screw, tests/data/README.md): its root flat is a
strip 0.125 mm wide and 170 mm long whose one side starts with a 1.2 mm edge the size field
refines; its flank runs out into a 2.2-degree spike between two helical edges.

Before: the short edge's spacing refined both 170 mm sides of the flat 1.8x (558 -> 1003
segments), the flank beside it then met 2.4 times the nodes on one side as on the other, and the
fallback left 0.120 of the interior nodes irregular; matching without that (the short edge takes
its share) put the spike's first nodes at equal distances, where the chords meet at 2.2 degrees
(min 0.039)."""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cadquery")
import occ_bridge as ob  # noqa: E402
from dmsh_cad import sampling as sa  # noqa: E402
from dmsh_cad import sizing  # noqa: E402
from dmsh_cad.surface import mesh_step, segment_counts  # noqa: E402

pytestmark = pytest.mark.occ
SCREW = Path(__file__).resolve().parents[1] / "data" / "b123d_m6_countersunk_screw.step"


@pytest.fixture(scope="module")
def screw():
    model = ob.extract_model(ob.load_step(SCREW))
    return model, sizing.default_size(model)


def helices(model) -> list[int]:
    """The thread's two whole-length helical edges (the root flat's sides)."""
    return [e.index for e in model.edges if e.length > 100]


@pytest.mark.parametrize("relief", [True, False])
def test_a_tiny_edge_of_a_strip_side_does_not_refine_the_whole_strip(screw, relief, monkeypatch):
    model, size = screw
    if not relief:
        monkeypatch.setattr(sizing, "TINY_RELIEF", np.inf)
    n0 = sizing.edge_segments(model, size)
    n, frozen = sizing.match_strip_sides(model, n0, size=size)
    grown = max(n[e] / n0[e] for e in helices(model))
    if relief:
        assert grown <= sizing.TINY_RELIEF
        # the root flat (the strip between the two helices) is still matched node for node
        (wire, _, _, _, chains), = [s for f in model.faces if (s := sizing.strip_of(model, f)) and set(helices(model)) <= set(s[0])]
        assert {int(e) for e in wire} <= frozen
        assert sum(n[wire[k]] for k in chains[0]) == sum(n[wire[k]] for k in chains[1])
    else:  # the short edge's spacing, the whole length: what the relief is for
        assert grown > 1.7


def test_the_spike_opens_and_no_count_changes(screw, monkeypatch):
    model, size = screw
    n, spacing = segment_counts(model, size)
    after = sa._sample(model, n, spacing, None)
    monkeypatch.setattr(sa, "SPIKE_SHRINK", (1.0,))  # no node may move: the sampling before
    before = sa._sample(model, n, spacing, None)
    assert np.array_equal(before.counts, after.counts)
    xyz_b, xyz_a = _xyz(model, before), _xyz(model, after)
    pairs = sa._spike_pairs(model, xyz_b)
    assert pairs, "the run-out spike is found"

    def angle(v, a, b, xyz):
        return sa._chord_angle(model.vertices[v], *(sa._first(model.edges[e], v, xyz[e]) for e in (a, b)))

    ang, v, a, b = pairs[0]
    assert np.degrees(ang) < 3
    assert np.degrees(angle(v, a, b, xyz_a)) > np.degrees(ang) + 0.5  # 2.27 -> 3.24 degrees
    for ang, v, a, b in pairs:  # no spike got sharper
        assert angle(v, a, b, xyz_a) >= ang - 1e-12


def _xyz(model, sampling) -> dict[int, np.ndarray]:
    """Each edge's nodes, vertices included, from a sampling."""
    out = {}
    for e in model.edges:
        ids = [sampling.node_id((e.index, j)) for j in range(int(sampling.counts[e.index]) + 1)]
        out[e.index] = sampling.xyz[ids]
    return out


def test_the_screw_meshes_valid_and_structured():
    """The issue-10 lines for this part: valid, irregular at most 0.10, the minimum not below the
    0.048 and the mean above the 0.861 of the pipeline before the decomposition stage."""
    mesh = mesh_step(SCREW, workers=2)
    mesh.validate(closed=True)
    q = mesh.quality()
    assert q["irregular"] <= 0.10
    assert q["min"] >= 0.048
    assert q["mean"] > 0.861
