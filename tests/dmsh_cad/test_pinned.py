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
    "samples/step/bracket.step": (3113, "018353fad985866d"),
    "samples/step/trimesh_base_interface.step": (16908, "7f2975a920068e57"),
    "samples/step/cylinder.step": (994, "39a2d296303c332c"),
    "tests/data/mechanism_assembly_support_bearing_shaft.stp": (1604, "e6c0803a783f0be8"),
}


def mesh_hash(mesh) -> str:
    """First 16 hex digits of the SHA-256 of the points' and quads' bytes."""
    data = np.ascontiguousarray(mesh.points).tobytes() + np.ascontiguousarray(mesh.quads).tobytes()
    return hashlib.sha256(data).hexdigest()[:16]


@pytest.mark.occ
@pytest.mark.parametrize("path", sorted(PINNED))
def test_mesh_is_pinned(path):
    quads, digest = PINNED[path]
    mesh = dmsh_cad.mesh_step(ROOT / path, workers=1, decompose="none")
    assert len(mesh.quads) == quads
    assert mesh_hash(mesh) == digest
