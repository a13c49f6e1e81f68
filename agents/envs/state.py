"""The mesher's 19-dimensional, rotation-invariant polar observation (paper section 3.1.2).

Front loops are counter-clockwise with the region on their left; vertex ``i - 1`` is the left
neighbour ``v_L1`` of the reference vertex ``v0 = i`` and ``i + 1`` the right one ``v_R1``.
"""

from __future__ import annotations

import numpy as np
import shapely

from agents.geometry.loops import roll

__all__ = ["N_NEIGH", "N_FAN", "BETA", "STATE_DIM", "local_frame", "wedge", "observe"]

N_NEIGH = 3
N_FAN = 3
BETA = 6.0  # L_scale = BETA * L_target
STATE_DIM = 2 * (2 * N_NEIGH + N_FAN) + 1


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def local_frame(front: np.ndarray, i: int, region: shapely.Polygon, eps: float | None = None) -> np.ndarray:
    """``(2, 2)`` rows x, y of the local frame at vertex i: x on the bisector of the two
    neighbours, flipped to point into the region when the test point ``v0 + eps x`` is outside;
    y is x turned 90 degrees counter-clockwise."""
    n = len(front)
    v0 = front[i]
    uL = _unit(front[(i - 1) % n] - v0)
    uR = _unit(front[(i + 1) % n] - v0)
    b = uL + uR
    if np.linalg.norm(b) < 1e-9:  # straight: the left normal of the front
        b = np.array([-uR[1], uR[0]])
    b = _unit(b)
    if eps is None:
        eps = 1e-3 * min(np.linalg.norm(front[(i - 1) % n] - v0), np.linalg.norm(front[(i + 1) % n] - v0))
    t = v0 + eps * b
    if not shapely.contains_xy(region, float(t[0]), float(t[1])):  # contains(Point), no Point made
        b = -b
    return np.array([b, [-b[1], b[0]]])


def wedge(front: np.ndarray, i: int, region: shapely.Polygon) -> tuple[np.ndarray, float, float]:
    """The local frame at vertex i and the wedge between its neighbours in that frame:
    ``(frame, aR, aL)`` with ``aR <= 0 <= aL`` the angles of v_R1 and v_L1 (radians), so the
    wedge swept from aR to aL contains the bisector (angle 0)."""
    n = len(front)
    v0 = front[i]
    frame = local_frame(front, i, region)
    dL = frame @ (front[(i - 1) % n] - v0)
    dR = frame @ (front[(i + 1) % n] - v0)
    aL = float(np.arctan2(dL[1], dL[0]))
    aR = float(np.arctan2(dR[1], dR[0]))
    if aL < 0:
        aL += 2 * np.pi
    if aR > 0:
        aR -= 2 * np.pi
    return frame, aR, aL


def _polar(frame: np.ndarray, v0: np.ndarray, p: np.ndarray, l_scale: float) -> tuple[float, float]:
    d = frame @ (p - v0)
    return float(np.hypot(*d) / l_scale), float(np.arctan2(d[1], d[0]) / np.pi)


def _ray_hit(v0, direction, front, skip, l_scale, e=None):
    """Distance along a ray from v0 to the first front edge it meets (edges in ``skip`` aside);
    ``e``: the front's edge vectors ``roll(front, -1) - front``, where the caller has them."""
    e = roll(front, -1, axis=0) - front if e is None else e
    return float(_ray_hits(v0, np.asarray(direction)[None], front, skip, l_scale, e)[0])


def _ray_hits(v0, directions, front, skip, l_scale, e):
    """:func:`_ray_hit` of ``(k, 2)`` rays at once: the same arithmetic element by element."""
    w = front - v0
    dx, dy = directions[:, :1], directions[:, 1:]
    den = dx * e[:, 1] - dy * e[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / den  # along the ray
        s = (w[:, 0] * dy - w[:, 1] * dx) / den  # along the edge
    ok = (np.abs(den) > 1e-14) & (t > 1e-12) & (s >= 0) & (s <= 1)
    ok[:, list(skip)] = False
    out = np.full(len(directions), float(l_scale))
    for k in range(len(directions)):
        if ok[k].any():
            out[k] = min(t[k][ok[k]].min(), l_scale)
    return out


def observe(
    front: np.ndarray, i: int, l_target: float, area_ratio: float, region: shapely.Polygon | None = None
) -> np.ndarray:
    """``(19,)`` float32 observation at reference vertex i of a counter-clockwise front.

    Layout: (r, phi) of the 3 left then the 3 right neighbours, (r, phi) of the 3 fan-ray hits in
    the wedge between v_L1 and v_R1, then the remaining-area ratio. r is over
    ``L_scale = 6 L_target`` (fan rays that hit nothing within L_scale give r = 1); phi is over pi.
    """
    front = np.asarray(front, dtype=float)
    n = len(front)
    region = shapely.Polygon(front) if region is None else region
    l_scale = BETA * l_target
    v0 = front[i]
    frame, aR, aL = wedge(front, i, region)
    out = []
    for k in range(1, N_NEIGH + 1):
        out.extend(_polar(frame, v0, front[(i - k) % n], l_scale))
    for k in range(1, N_NEIGH + 1):
        out.extend(_polar(frame, v0, front[(i + k) % n], l_scale))
    # fan rays: evenly inside the wedge from v_R1's direction to v_L1's, through the interior
    skip = {(i - 1) % n, i}  # the two edges at v0
    e = roll(front, -1, axis=0) - front  # the same for the three rays
    angs = [aR + (aL - aR) * k / (N_FAN + 1) for k in range(1, N_FAN + 1)]
    dirs = np.array([frame.T @ np.array([np.cos(ang), np.sin(ang)]) for ang in angs])
    for ang, r in zip(angs, _ray_hits(v0, dirs, front, skip, l_scale, e)):
        out.extend((float(r) / l_scale, float(ang / np.pi)))
    out.append(float(area_ratio))
    return np.asarray(out, dtype=np.float32)
