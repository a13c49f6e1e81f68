"""Generated concave domains for the block-decomposition agent (paper section 4.2).

Simply connected outlines with reflex corners of every severity, about unit span, sampled at
an element length ``h`` of 1/24 to 1/48 of the span (the pipeline's resampling and parity rule,
:func:`agents.hole.domains.holed_domain`): L, T, U, plus and comb shapes (right-angled reflex
corners, prongs of varied width and depth), stars (sharp reflex corners between spikes),
rectilinear spirals (a long corridor, reflex corners in a row) and random star-shaped polygons
(reflex corners of any angle). Half of them are turned by a random angle. Everything is drawn
from the generator given: the same seed, the same domains.
"""

from __future__ import annotations

import numpy as np
import shapely

from agents.hole.domains import HoledDomain, holed_domain

__all__ = ["KINDS", "SPAN_OVER_H", "concave_domain", "concave_domains"]

KINDS = ("L", "T", "U", "plus", "comb", "star", "spiral", "random")
"""The outline kinds, drawn uniformly."""
SPAN_OVER_H = (24.0, 48.0)
"""The outline's span over the element length h, drawn uniformly."""


def _outline(rng: np.random.Generator, kind: str) -> np.ndarray:
    """Corner points of a counter-clockwise outline of about unit span."""
    u = lambda a, b: float(rng.uniform(a, b))  # noqa: E731
    if kind == "L":
        a, b = u(0.25, 0.75), u(0.25, 0.75)
        return np.array([(0, 0), (1, 0), (1, a), (b, a), (b, 1), (0, 1)])
    if kind == "T":
        w, t = u(0.2, 0.5), u(0.2, 0.5)
        x0 = u(0.05, 0.95 - w)
        return np.array([(x0, 0), (x0 + w, 0), (x0 + w, 1 - t), (1, 1 - t), (1, 1), (0, 1), (0, 1 - t), (x0, 1 - t)])
    if kind == "U":
        w, d = u(0.2, 0.5), u(0.3, 0.8)
        x0 = u(0.15, 0.85 - w)
        return np.array([(0, 0), (1, 0), (1, 1), (x0 + w, 1), (x0 + w, 1 - d), (x0, 1 - d), (x0, 1), (0, 1)])
    if kind == "plus":
        a, b = u(0.2, 0.4), u(0.6, 0.8)
        c, d = u(0.2, 0.4), u(0.6, 0.8)
        return np.array([(a, 0), (b, 0), (b, c), (1, c), (1, d), (b, d), (b, 1), (a, 1), (a, d), (0, d), (0, c), (a, c)])
    if kind == "comb":
        n = int(rng.integers(2, 5))  # prongs; their sides and the gaps between them vary
        base = u(0.2, 0.4)
        xs = np.concatenate([[0.0], np.sort(rng.uniform(0.05, 0.95, 2 * n - 2)), [1.0]])
        while np.diff(xs).min() < 0.06:  # no prong or gap thinner than about 2.5 h
            xs = np.concatenate([[0.0], np.sort(rng.uniform(0.05, 0.95, 2 * n - 2)), [1.0]])
        top = base + (1 - base) * rng.uniform(0.5, 1.0, n)
        pts = [(0.0, 0.0), (1.0, 0.0)]
        for k in range(n - 1, -1, -1):  # up the right side of prong k, across, down to the base
            pts += [(xs[2 * k + 1], top[k]), (xs[2 * k], top[k])]
            if k:
                pts += [(xs[2 * k], base), (xs[2 * k - 1], base)]
        return np.array(pts[:-1] if pts[-1] == pts[0] else pts)
    if kind == "star":
        n = int(rng.integers(4, 8))
        r_in = u(0.3, 0.6)
        t = np.arange(2 * n) * np.pi / n + u(0, np.pi)
        r = np.where(np.arange(2 * n) % 2 == 0, 0.5, 0.5 * r_in)
        return np.column_stack([r * np.cos(t), r * np.sin(t)])
    if kind == "spiral":
        # a square spiral corridor of width w, walls w thick between its passes
        w = u(0.12, 0.2)
        length, step, path = 1.0 - w, 2.0 * w, [np.array([0.5 * w, 0.5 * w])]
        heading = [np.array(d, float) for d in ((1, 0), (0, 1), (-1, 0), (0, -1))]
        lengths = [length, length, length]
        k = 1
        while lengths[-1] - k * step > 1.5 * w and len(lengths) < 4 * int(rng.integers(1, 3)) + 2:
            lengths += [length - k * step, length - k * step]
            k += 1
        for i, ln in enumerate(lengths):
            path.append(path[-1] + ln * heading[i % 4])
        band = shapely.LineString(path).buffer(0.5 * w, cap_style="flat", join_style="mitre")
        return np.asarray(shapely.geometry.polygon.orient(band, 1.0).exterior.coords)[:-1]
    if kind == "random":
        n = int(rng.integers(7, 14))
        t = np.sort(rng.uniform(0, 2 * np.pi, n))
        r = 0.5 * rng.uniform(0.35, 1.0, n)
        return np.column_stack([r * np.cos(t), r * np.sin(t)])
    raise ValueError(f"unknown kind {kind!r}")


def concave_domain(rng: np.random.Generator, kind: str | None = None) -> HoledDomain:
    """One random concave domain (see the module docstring); ``kind`` one of :data:`KINDS`
    (default: drawn uniformly)."""
    from dmsh_cad.errors import GeometryError

    while True:
        k = KINDS[int(rng.integers(len(KINDS)))] if kind is None else kind
        h = 1.0 / rng.uniform(*SPAN_OVER_H)
        outer = _outline(rng, k)
        poly = shapely.Polygon(outer)
        if not poly.is_valid or poly.area <= 0:
            continue
        outer = np.asarray(shapely.geometry.polygon.orient(poly, 1.0).exterior.coords)[:-1]
        if rng.uniform() < 0.5:
            c, s = np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a)
            outer = outer @ np.array([[c, -s], [s, c]]).T
        try:
            return holed_domain(outer, [], h, k)
        except GeometryError:
            continue


def concave_domains(seed: int, count: int, kind: str | None = None) -> list[HoledDomain]:
    """``count`` domains from ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    return [concave_domain(rng, kind) for _ in range(count)]
