"""Training and evaluation domains for the meshing agent.

* Phase 1 (pre-training): the unit square, ``n`` nodes per side.
* Phase 2 (ensemble training): generated boundaries (stars, rectangles of several aspect ratios,
  L/T/U shapes, random convex and non-convex polygons) and the *training* half of the
  FreeMesh-RL domains of ``../shared/domains``.
* Evaluation: the *held-out* half of those domains (:data:`HELD_OUT`), whole families kept out
  (a fine and a coarse version of one shape are on the same side of the split).

Every loop returned is counter-clockwise with an even node count, ready for ``MeshEnv.reset``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from agents.geometry.loops import edge_lengths, loop_defects, resample_loop, signed_area

__all__ = [
    "HELD_OUT",
    "TRAIN_SHARED",
    "SHARED_DIR",
    "unit_square",
    "generated_domain",
    "load_domain",
    "shared_domains",
]

SHARED_DIR = Path(__file__).resolve().parents[2].parent / "shared" / "domains"

#: FreeMesh-RL domains never seen in training (whole families: boundary even numbers,
#: random2*, star*, problem)
HELD_OUT = (
    "boundary4", "boundary6", "boundary8", "boundary10", "boundary12", "boundary14", "boundary16",
    "problem", "random2", "random2_1", "random2_2", "star", "star1", "star2",
)
#: FreeMesh-RL domains the ensemble phase may draw
TRAIN_SHARED = (
    "basic", "basic1", "basic2", "boundary5", "boundary7", "boundary9", "boundary11",
    "boundary13", "boundary15", "easy1", "easy1_1", "random1", "random1_1", "reward_calibration",
)


def _even_ccw(loop: np.ndarray) -> np.ndarray:
    loop = np.asarray(loop, dtype=float)
    if signed_area(loop) < 0:
        loop = loop[::-1].copy()
    if len(loop) % 2:  # one node in the middle of the longest edge
        j = int(np.argmax(edge_lengths(loop)))
        loop = np.insert(loop, j + 1, 0.5 * (loop[j] + loop[(j + 1) % len(loop)]), axis=0)
    return loop


def unit_square(n: int) -> np.ndarray:
    """The unit square with ``n`` segments per side (``4 n`` nodes)."""
    s = np.arange(n) / n
    one, zero = np.ones(n), np.zeros(n)
    return np.concatenate(
        [np.c_[s, zero], np.c_[one, s], np.c_[1 - s, one], np.c_[zero, 1 - s]]
    )


def _poly(corners, h: float) -> np.ndarray:
    return resample_loop(np.asarray(corners, dtype=float), h)


def generated_domain(rng: np.random.Generator) -> np.ndarray:
    """One random boundary, scaled to about unit size, ``L = mean edge length``."""
    kind = int(rng.integers(6))
    h = float(rng.uniform(0.06, 0.16))
    if kind == 0:  # smooth star
        n = 2 * int(rng.integers(12, 40))
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        r = 1.0 + rng.uniform(0.05, 0.3) * np.sin(int(rng.integers(2, 6)) * t + rng.uniform(0, 6))
        loop = np.c_[r * np.cos(t), r * np.sin(t)]
    elif kind == 1:  # rectangle
        a = float(rng.uniform(1.0, 4.0))
        loop = _poly([(0, 0), (a, 0), (a, 1), (0, 1)], h * np.sqrt(a))
    elif kind == 2:  # L, T or U shape
        w = float(rng.uniform(0.3, 0.6))
        shapes = [
            [(0, 0), (1, 0), (1, w), (w, w), (w, 1), (0, 1)],
            [(0, 0), (1, 0), (1, w), (0.5 + w / 2, w), (0.5 + w / 2, 1), (0.5 - w / 2, 1), (0.5 - w / 2, w), (0, w)],
            [(0, 0), (1, 0), (1, 1), (1 - w / 2, 1), (1 - w / 2, w), (w / 2, w), (w / 2, 1), (0, 1)],
        ]
        loop = _poly(shapes[int(rng.integers(3))], h)
    elif kind == 3:  # random convex polygon
        m = int(rng.integers(3, 8))
        t = np.sort(rng.uniform(0, 2 * np.pi, m))
        loop = _poly(np.c_[np.cos(t), np.sin(t)], h)
    elif kind == 4:  # random star-shaped polygon with sharp corners
        m = int(rng.integers(5, 10))
        t = np.sort(rng.uniform(0, 2 * np.pi, m))
        r = rng.uniform(0.55, 1.0, m)
        loop = _poly(np.c_[r * np.cos(t), r * np.sin(t)], h)
    else:  # trapezoid / parallelogram
        a, b, s = rng.uniform(0.5, 1.5), rng.uniform(0.3, 1.2), rng.uniform(-0.4, 0.4)
        loop = _poly([(0, 0), (a, 0), (a + s + (b - a) / 2, 1), (s - (b - a) / 2, 1)], h)
    if loop_defects(loop) or len(loop) < 8:
        return generated_domain(rng)
    return _even_ccw(loop)


def load_domain(path: Path) -> np.ndarray | None:
    """A FreeMesh-RL JSON loop ready for the environment, or None when invalid as given.

    Coarse polygons (fewer than 24 nodes, given by their corners) are resampled at 1/40 of their
    size, as the planar benchmark does; an odd fine loop is left out (None)."""
    a = np.asarray(json.loads(Path(path).read_text()), dtype=float)
    if len(a) > 1 and np.array_equal(a[0], a[-1]):
        a = a[:-1]
    if loop_defects(a):
        return None
    if len(a) < 24:
        a = resample_loop(a, float(np.ptp(a, axis=0).max()) / 40.0)
        a = _even_ccw(a)
    elif len(a) % 2:
        return None
    if signed_area(a) < 0:
        a = a[::-1].copy()
    return a


def shared_domains(names=None, folder: Path | None = None) -> dict[str, np.ndarray]:
    """``name -> loop`` for the FreeMesh-RL domains in ``folder`` (default ../shared/domains),
    restricted to ``names`` when given; invalid ones are left out."""
    folder = Path(folder) if folder is not None else SHARED_DIR
    out = {}
    for f in sorted(folder.glob("**/*.json")):
        if names is not None and f.stem not in names:
            continue
        loop = load_domain(f)
        if loop is not None:
            out[f.stem] = loop
    return out
