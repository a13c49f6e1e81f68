"""Planar frames for faces whose UV rectangle is a bad place to mesh in, and the closed faces
that have no boundary at all.

* :class:`PolarFrame` — a periodic face with one pole or apex (a dome, a cone's tip, a
  revolved profile that closes on its axis, a drill point). In UV the pole is a whole side of
  the rectangle; seen along the axis (the old "flat" frame) a steep dome is squashed at its rim.
  The polar frame is conformal for surfaces of revolution: with ``rho`` the arc length from the
  pole along the profile and ``C(rho)`` the circumference there, a point goes to
  ``r (cos phi, sin phi)`` with ``phi = Theta (u - u0) / P`` and
  ``d ln r / d rho = Theta / C(rho)``. Angles are kept everywhere but at the pole, where they
  are multiplied by ``2 pi s / Theta`` (``s = C / (2 pi rho)`` at the pole: ``sin`` of a cone's
  half angle, 1 for a sphere). The face becomes a sector of angle ``Theta = min(2 pi s,
  3 pi / 2)``: the seam's two sides are its straight sides (same node ids, so the mesh closes
  across them) and the pole is its corner. A cone's tip is then meshed isometrically; a sphere's
  pole gets three quads of 120 degrees.
* :func:`split_at_poles` — where a polar frame would be poor (a long revolved profile closing on
  its axis, a narrow cone) or a face has two poles and holes (a drilled sphere): a fan of quads
  around each pole (:func:`fan_quads`) and the rest of the face as a band.
* :class:`BandFrame` — a periodic band whose circumference changes along it (a frustum, a
  revolved profile, the band between fans): conformal on surfaces of revolution.
* :func:`closed_face_quads` — a face bounded by nothing but seams and poles (a whole sphere,
  a closed B-spline blob): a cubed-sphere grid cast onto the surface from its centre.
"""

from __future__ import annotations

import numpy as np

import occ_bridge as ob
from occ_bridge.model import BRepModel

__all__ = ["BandFrame", "PolarFrame", "fan_quads", "closed_face_quads", "is_closed_face", "periodic_axis", "split_at_poles"]

THETA_MAX = 1.5 * np.pi
#: below this sector angle the planar mesher covers the apex with one quad, whose two seam
#: nodes are the same node: a narrow cone (half angle under about 22 degrees) is not developed
THETA_MIN = 0.72 * np.pi
MAX_DISTORTION = 6.0  # largest ratio of length scales over a polar frame (else: fans and a band)


def is_closed_face(model: BRepModel, face: int) -> bool:
    """The face is a sphere topologically: its wires hold only seams and poles, and at least one
    pole (a torus, seams only, is a periodic grid in UV instead)."""
    uses = [model.edges[ei] for w in model.faces[face].wires for ei, _ in w]
    return all(e.seam or e.degenerate for e in uses) and any(e.degenerate for e in uses)


class PolarFrame:
    """The conformal polar frame of one face (see the module docstring).

    Build it with :meth:`for_face`, which returns ``None`` where the face is not a periodic face
    with exactly one pole.
    """

    def __init__(self, model, face, axis, u0, period, v_pole, v_far, theta, v_tab, r_tab, orient):
        self.model, self.face = model, face
        self.axis = axis  # 0: periodic in u, pole at v = v_pole; 1: the other way round
        self.u0, self.period = u0, period
        self.v_pole, self.v_far = v_pole, v_far
        self.theta = theta
        self.v_tab, self.r_tab = v_tab, r_tab  # r increases along the table
        self.orient = orient  # +1 when the frame keeps the (u, v) orientation

    @classmethod
    def for_face(cls, model: BRepModel, face: int, loops) -> PolarFrame | None:
        f = model.faces[face]
        wires_edges = [ei for w in f.wires for ei, _ in w]
        degen = sorted({ei for ei in wires_edges if model.edges[ei].degenerate})
        seams = {ei for ei in wires_edges if model.edges[ei].seam}
        if len(degen) != 1 or not seams:
            return None
        info = _pole_line(model, face, loops, degen[0])
        if info is None:
            return None
        axis, lo, period, v_pole, v_far = info
        return cls.build(model, face, axis, lo, period, v_pole, v_far, loops[0][0])

    @classmethod
    def build(cls, model, face, axis, lo, period, v_pole, v_far, outer_uv) -> PolarFrame | None:
        """The frame of the part of a face between its pole line ``v = v_pole`` and ``v_far``
        (``axis`` 0: periodic in u over ``[lo, lo + period]``); ``outer_uv`` (the outer loop in
        UV) decides the orientation. ``None`` where the map would distort lengths too much."""
        if period <= 0 or v_far == v_pole:
            return None
        # tables along the profile, dense near the pole
        t = np.linspace(0.0, 1.0, 241)[1:] ** 2
        v = v_pole + (v_far - v_pole) * t
        g_along, C = _profile(model, face, axis, lo, period, v)
        dv = np.abs(np.diff(np.r_[v_pole, v]))
        ga = np.r_[g_along[0], g_along]
        rho = np.cumsum(0.5 * (ga[1:] + ga[:-1]) * dv)
        if not (np.all(np.isfinite(rho)) and rho[-1] > 0 and C[-1] > 0):
            return None
        k = min(4, len(rho) - 1)
        s = float(C[k] / (2 * np.pi * rho[k])) if rho[k] > 0 else 1.0
        if not (0.01 < s < 2.0):
            return None
        theta = float(min(2 * np.pi * s, THETA_MAX))
        if theta < THETA_MIN:
            return None
        # ln r from the far end down, r(far) = C(far) / theta (lengths about right there)
        inv = theta / np.maximum(C, 1e-300)
        seg = 0.5 * (inv[1:] + inv[:-1]) * np.diff(rho)
        lnr = np.log(C[-1] / theta) - np.r_[np.cumsum(seg[::-1])[::-1], 0.0]
        r = np.exp(lnr)
        if not np.all(np.diff(r) > 0):
            return None
        # a conformal map shrinks lengths by exp(-theta * int drho / C): where the far end is
        # itself almost a pole (a profile that nearly closes again) that is no frame to mesh in
        lam = r * theta / np.maximum(C, 1e-300)
        far = rho >= 0.05 * rho[-1]
        if lam[far].max() > MAX_DISTORTION * lam[far].min():
            return None
        # below the table's first row: r ~ rho ** (theta / (2 pi s)), r = 0 at the pole
        v_tab = np.r_[v_pole, v]
        r_tab = np.r_[0.0, r]
        frame = cls(model, face, axis, lo, period, v_pole, v_far, theta, v_tab, r_tab, 1)
        # orientation: the signed area of the outer loop in both frames
        frame.orient = 1 if (_area(outer_uv) > 0) == (_area(frame.to_xy(outer_uv)) > 0) else -1
        return frame

    def _order(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        uv = np.atleast_2d(uv)
        return (uv[:, 0], uv[:, 1]) if self.axis == 0 else (uv[:, 1], uv[:, 0])

    def _r_of_v(self, v: np.ndarray) -> np.ndarray:
        if self.v_far > self.v_pole:
            return np.interp(v, self.v_tab, self.r_tab)
        return np.interp(-v, -self.v_tab, self.r_tab)

    def to_xy(self, uv: np.ndarray) -> np.ndarray:
        u, v = self._order(uv)
        r = self._r_of_v(v)
        phi = self.theta * np.clip((u - self.u0) / self.period, 0.0, 1.0)
        return np.column_stack([r * np.cos(phi), r * np.sin(phi)])

    def to_uv(self, xy: np.ndarray) -> np.ndarray:
        xy = np.atleast_2d(xy)
        r = np.hypot(xy[:, 0], xy[:, 1])
        phi = np.arctan2(xy[:, 1], xy[:, 0])
        phi = np.where(phi < -0.25 * np.pi, phi + 2 * np.pi, phi)  # the sector spans [0, theta]
        u = self.u0 + self.period * np.clip(phi / self.theta, 0.0, 1.0)
        v = np.interp(r, self.r_tab, self.v_tab)
        return np.column_stack([u, v]) if self.axis == 0 else np.column_stack([v, u])

    def without_pole(self, loops):
        """The face's loops without the degenerate edge's node (the pole is the seam's end node
        already, and both are the frame's origin): ``[(uv, keys), ...]``."""
        out = []
        for uv, keys in loops:
            keep = [i for i, (ei, _) in enumerate(keys) if not self.model.edges[ei].degenerate]
            out.append((uv[keep], [keys[i] for i in keep]))
        return out


def _profile(model, face, axis, lo, period, v):
    """Along a periodic face at the iso-lines ``v`` (``axis``: the periodic direction):
    ``|dS/dv|`` averaged around, and the circumference ``C``; both ``(len(v),)``."""
    us = lo + period * (np.arange(8) + 0.5) / 8
    uu, vv = np.meshgrid(us, v)
    P = np.column_stack([uu.ravel(), vv.ravel()] if axis == 0 else [vv.ravel(), uu.ravel()])
    G = ob.surface_metric(model, face, P).reshape(len(v), len(us), 2, 2)
    g_along = np.sqrt(np.maximum(G[..., 1 - axis, 1 - axis], 0)).mean(axis=1)
    C = period * np.sqrt(np.maximum(G[..., axis, axis], 0)).mean(axis=1)
    return g_along, C


def _pole_line(model, face, loops, edge):
    """``(axis, lo, period, v_pole, v_far)`` of the degenerate ``edge`` of a periodic face: the
    pole line runs along the periodic direction ``axis`` at ``v = v_pole``; ``v_far`` is the
    face's other bound across it. ``None`` where the edge is not in the loops."""
    pole = None
    for uv, keys in loops:
        for i, (ei, _) in enumerate(keys):
            if ei == edge:
                pole = (uv[i], uv[(i + 1) % len(uv)])
    if pole is None:
        return None
    d = np.abs(pole[1] - pole[0])
    axis = 0 if d[0] > d[1] else 1
    umin, umax, vmin, vmax = model.faces[face].uv_bounds
    lo, hi = ((umin, umax), (vmin, vmax))[axis]
    plo, phi_ = ((vmin, vmax), (umin, umax))[axis]
    v_pole = float(pole[0][1 - axis])
    v_far = phi_ if abs(v_pole - plo) < abs(v_pole - phi_) else plo
    return axis, lo, hi - lo, v_pole, v_far


def split_at_poles(model: BRepModel, face: int, loops, size: float):
    """Cut a periodic face with one or two poles into a cap around each pole and the band
    between, along iso-lines through seam nodes.

    A cap is one ring around its pole, cut through the seam node nearest the pole (or a new
    one on the seam), and becomes a fan of ``q`` quads, each over two of the ring's ``2 q``
    nodes (``q`` from 2 to 4, so that the angles at the pole are near 90 degrees: 4 on a
    sphere, 3 at a drill point); the band is meshed like a cylinder's side (its conformal band
    frame). The cut is a circle of new nodes that only this face sees, an even number, so both
    sides keep even totals. Used where one polar frame for the whole face would distort lengths too much (a
    long revolved profile that closes on its axis) or where a face has two poles and holes (a
    ball valve's ball, a sphere drilled across).

    Returns:
        ``(caps, band, new_nodes)`` or ``None``: ``caps`` a list of ``(pole key, ring keys,
        ring UV)``, each cap one ring of ``2 q`` nodes around its pole meshed as ``q`` quads
        (:func:`fan_quads`),
        ``band`` ``[(uv, keys), ...]`` (outer loop first), ``new_nodes`` ``(k, 2)`` UV of the
        cut nodes, named in keys as ``("v", i)``.
    """
    edges = model.edges
    f = model.faces[face]
    degen = sorted({ei for w in f.wires for ei, _ in w if edges[ei].degenerate})
    if not degen or len(degen) > 2:
        return None
    loops = [(uv.copy(), list(ks)) for uv, ks in loops]
    infos = []
    for d in degen:
        info = _pole_line(model, face, loops, d)
        if info is None:
            return None
        infos.append(info)
    axis = infos[0][0]
    if any(i[0] != axis for i in infos):
        return None
    other_v = _other_v(edges, loops, axis, infos)
    if other_v is None:
        return None
    new_nodes: list[np.ndarray] = []
    caps = []
    for d, info in zip(degen, infos):
        if not _cut_pole(model, face, loops, d, info, other_v, new_nodes, caps):
            return None
    return caps, loops, np.array(new_nodes).reshape(-1, 2)


def _other_v(edges, loops, axis: int, infos) -> np.ndarray | None:
    """The v of every node not on a seam or a pole (None where the cut has no room)."""
    other_v = []
    for uv, ks in loops:
        for p, (ei, _) in zip(uv, ks):
            if ei != "v" and not (edges[ei].seam or edges[ei].degenerate):
                other_v.append(p[1 - axis])
    if not other_v:
        if len(infos) != 2:
            return None
        # a closed face (seams and two poles only): the caps stay clear of the middle
        other_v = [0.5 * (infos[0][3] + infos[1][3])]
    return np.array(other_v)


def _cut_pole(model: BRepModel, face: int, loops: list, d: int, info, other_v, new_nodes: list, caps: list) -> bool:
    """Cut the cap of pole edge ``d`` off its loop in ``loops`` (in place), appending the cut's
    new nodes and the cap; False where it cannot be cut."""
    edges = model.edges
    axis, lo, period, v_pole, v_far = info
    # the loop holding the pole, rolled so that the pole sits in its middle
    li = next(k for k, (_, ks) in enumerate(loops) if any(ei == d for ei, _ in ks))
    uv, ks = loops[li]
    i_d = next(i for i, (ei, _) in enumerate(ks) if ei == d)
    shift = len(ks) // 2 - i_d
    uv, ks = np.roll(uv, shift, axis=0), ks[-shift:] + ks[:-shift] if shift else ks
    i_d = len(ks) // 2
    sgn = 1.0 if v_far > v_pole else -1.0

    def dist(vv):
        return sgn * (vv - v_pole)  # distance from the pole in v

    nearest = float(dist(other_v).min())
    if nearest <= 0:
        return False
    # the seam nodes on each side of the pole, walking away from it
    fwd, back = _seam_run(edges, ks, i_d, 1), _seam_run(edges, ks, i_d, -1)
    # cut through a seam node present on both sides, 0.6 of the way to the nearest other node
    # or closer, where the cap's polar frame is still good
    va = {round(float(dist(uv[i][1 - axis])), 9): i for i in fwd}
    vb = {round(float(dist(uv[i][1 - axis])), 9): i for i in back}
    both = sorted(x for x in va if x in vb and 0 < x <= 0.6 * nearest)
    if not both and fwd and back:
        got = _new_seam_node(uv, ks, fwd, back, i_d, 0.6 * nearest, dist, v_pole, sgn, axis, new_nodes)
        if got is None:
            return False
        uv, ks, i_d, va, vb, both = got
    if not both:
        return False
    # the cap is one ring: cut at the seam node nearest the pole
    x = both[0]
    v_cut = v_pole + sgn * x
    ia, ib = va[x], vb[x]
    cut = _cap_cut(model, face, uv, ia, ib, i_d, axis, lo, period, v_cut)
    if cut is None:
        return False
    base = len(new_nodes)
    new_nodes.extend(cut)
    cut_keys = [("v", base + j) for j in range(len(cut))]
    caps.append((ks[i_d + 1], [ks[ia]] + cut_keys, np.concatenate([uv[[ia]], cut])))
    # the band keeps the rest, with the cut where the pole was
    loops[li] = (np.concatenate([uv[: ib + 1], cut, uv[ia:]]), ks[: ib + 1] + cut_keys + ks[ia:])
    return True


def _new_seam_node(uv, ks, fwd, back, i_d, x, dist, v_pole, sgn, axis, new_nodes):
    """No seam node close enough to the pole: a new one on the seam at distance ``x`` (both
    sides; the seam is this face's alone, and a node on it adds two to the total: parity
    holds). Returns ``(uv, ks, i_d, va, vb, both)`` of the loop with it, or None."""
    ja = next((j for j, i in enumerate(fwd) if dist(uv[i][1 - axis]) > x), None)
    jb = next((j for j, i in enumerate(back) if dist(uv[i][1 - axis]) > x), None)
    if ja is None or jb is None or ja == 0:
        return None
    key = ("v", len(new_nodes))
    p_a = uv[fwd[ja - 1]].copy()
    p_a[1 - axis] = v_pole + sgn * x
    p_b = uv[back[max(jb - 1, 0)]].copy()
    p_b[1 - axis] = v_pole + sgn * x
    new_nodes.append(p_a.copy())
    # insert after fwd[ja-1] (side A runs away from the pole) and before back[jb-1]
    # (side B runs toward it in loop order; before the pole line where jb is 0)
    at_a, at_b = fwd[ja - 1] + 1, (back[jb - 1] if jb > 0 else i_d)
    uv = np.concatenate([uv[:at_b], p_b[None], uv[at_b:at_a], p_a[None], uv[at_a:]])
    ks = ks[:at_b] + [key] + ks[at_b:at_a] + [key] + ks[at_a:]
    i_d += 1
    va = {round(float(dist(uv[i][1 - axis])), 9): i for i in range(i_d + 1, len(ks)) if ks[i] == key}
    vb = {round(float(dist(uv[i][1 - axis])), 9): i for i in range(0, i_d) if ks[i] == key}
    return uv, ks, i_d, va, vb, sorted(x for x in va if x in vb)


def _cap_cut(model, face, uv, ia, ib, i_d, axis, lo, period, v_cut):
    """UV of the ``2 q - 1`` new nodes of the cut at ``v_cut`` from side B (node ``ib``) to
    side A (``ia``): ``q`` quads around the pole, each over two cut segments, ``2 pi / q``
    near 90 degrees (``q`` from 2 to 4). None where the ring is degenerate."""
    u_a, u_b = uv[ia][axis], uv[ib][axis]
    ring3 = ob.uv_to_xyz(model, face, _iso(axis, np.linspace(lo, lo + period, 33), v_cut))
    C = float(np.linalg.norm(np.diff(ring3, axis=0), axis=1).sum())
    rho = float(np.linalg.norm(ob.uv_to_xyz(model, face, uv[[ia]])[0] - ob.uv_to_xyz(model, face, uv[[i_d + 1]])[0]))
    if not (rho > 0 and C > 0):
        return None
    q = int(np.clip(round(4 * C / (2 * np.pi * rho)), 2, 4))
    k = 2 * q
    us = u_b + (u_a - u_b) * np.arange(1, k) / k  # from side B to side A (the pole line's way)
    return _iso(axis, us, v_cut)


def _seam_run(edges, keys, start, step) -> list[int]:
    """Indices of the seam nodes next to ``start`` in a loop's ``keys``, walking by ``step``."""
    out, i = [], start + step
    while 0 <= i < len(keys) and keys[i][0] != "v" and edges[keys[i][0]].seam:
        out.append(i)
        i += step
    return out


def fan_quads(pole: int, ring: list[int]) -> np.ndarray:
    """``(q, 4)`` quads of a pole and its ring of ``2 q`` nodes: ``(pole, r[2i], r[2i+1],
    r[2i+2])``."""
    k = len(ring)
    return np.array([[pole, ring[2 * i], ring[2 * i + 1], ring[(2 * i + 2) % k]] for i in range(k // 2)], dtype=np.int64)


def _iso(axis, us, v):
    us = np.asarray(us, dtype=float)
    vv = np.full(len(us), float(v))
    return np.column_stack([us, vv]) if axis == 0 else np.column_stack([vv, us])


def _area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def closed_face_quads(model: BRepModel, face: int, size: float):
    """A cubed-sphere quad grid on a face with no boundary.

    Directions of an equiangular cube grid (``k x k`` per cube side, nodes shared along the
    cube's edges) are cast from the face's centre onto the surface; ``k`` gives edges of about
    ``size`` (at least 4 per side, so 22.5 degrees or less per segment on a sphere).

    Returns:
        ``(xyz, quads, normals, uv)`` with quads counter-clockwise seen from outside.
    """
    umin, umax, vmin, vmax = model.faces[face].uv_bounds
    g = np.linspace(0.05, 0.95, 9)
    U, V = np.meshgrid(umin + (umax - umin) * g, vmin + (vmax - vmin) * g)
    probe = ob.uv_to_xyz(model, face, np.c_[U.ravel(), V.ravel()])
    centre = 0.5 * (probe.min(axis=0) + probe.max(axis=0))
    radius = float(np.linalg.norm(probe - centre, axis=1).mean())
    k = int(max(4, np.ceil(0.5 * np.pi * radius / size)))
    dirs, quads = _cube_grid(k)
    xyz, uv = ob.cast_to_face(model, face, centre, dirs)
    nrm = ob.surface_normals(model, face, uv)
    # orient every quad with the face's outward normal
    p = xyz[quads]
    qn = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    if float(np.einsum("ij,ij->", qn, nrm[quads].mean(axis=1))) < 0:
        quads = quads[:, ::-1].copy()
    return xyz, quads, nrm, uv


def _cube_grid(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions and quads of an equiangular cubed sphere, ``6 k^2`` quads, nodes shared
    by integer lattice position on the cube's surface."""
    ids: dict[tuple[int, int, int], int] = {}
    pts: list[tuple[int, int, int]] = []

    def node(ijk):
        if ijk not in ids:
            ids[ijk] = len(pts)
            pts.append(ijk)
        return ids[ijk]

    quads = []
    for ax in range(3):
        for side in (0, k):
            a1, a2 = (ax + 1) % 3, (ax + 2) % 3
            for i in range(k):
                for j in range(k):
                    cell = []
                    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        c = [0, 0, 0]
                        c[ax], c[a1], c[a2] = side, i + di, j + dj
                        cell.append(node(tuple(c)))
                    quads.append(cell if side == k else cell[::-1])
    lattice = np.array(pts, dtype=float)
    cube = np.tan(0.5 * np.pi * (lattice / k - 0.5))  # equiangular: tan of -45..45 degrees
    # the coordinate on the cube's side stays at +-1
    cube[lattice == 0] = -1.0
    cube[lattice == k] = 1.0
    dirs = cube / np.linalg.norm(cube, axis=1)[:, None]
    return dirs, np.array(quads, dtype=np.int64)


class BandFrame:
    """The conformal frame of a periodic band (the side of a cone frustum, a revolved profile,
    the band left between a face's polar caps): ``x = W (u - u0) / P`` around and
    ``y = W * integral(d rho / C)`` along, with ``rho`` the arc length along the profile and
    ``C`` the circumference. On a surface of revolution it keeps angles exactly (a Mercator
    map); lengths scale by ``W / C``, so the planar mesher sees the boundary's spacing graded
    where the 3D spacing is even. ``W`` is the mean circumference.
    """

    orient = 1  # (u, v) -> (x, y) keeps the orientation

    def __init__(self, axis, u0, period, width, v_tab, y_tab, spread):
        self.axis, self.u0, self.period, self.width = axis, u0, period, width
        self.v_tab, self.y_tab = v_tab, y_tab  # y increases along the table
        self.spread = spread  # largest over smallest circumference

    @classmethod
    def build(cls, model: BRepModel, face: int, axis: int, lo: float, period: float, v0: float, v1: float):
        """The frame over ``v`` in ``[v0, v1]`` of a face periodic along ``axis`` (0: u) over
        ``[lo, lo + period]``; ``None`` where the circumference vanishes inside the range."""
        if v1 < v0:
            v0, v1 = v1, v0
        if not (period > 0 and v1 > v0):
            return None
        v = np.linspace(v0, v1, 161)
        g_along, C = _profile(model, face, axis, lo, period, v)
        if not (np.all(np.isfinite(C)) and C.min() > 1e-9 * max(C.max(), 1e-300)):
            return None
        width = float(np.mean(C))
        drho = 0.5 * (g_along[1:] + g_along[:-1]) * np.diff(v)
        y = np.r_[0.0, np.cumsum(width * drho * 0.5 * (1 / C[1:] + 1 / C[:-1]))]
        if not np.all(np.diff(y) > 0):
            return None
        return cls(axis, lo, period, width, v, y, float(C.max() / C.min()))

    def _order(self, uv):
        uv = np.atleast_2d(uv)
        return (uv[:, 0], uv[:, 1]) if self.axis == 0 else (uv[:, 1], uv[:, 0])

    def to_xy(self, uv: np.ndarray) -> np.ndarray:
        u, v = self._order(uv)
        x = self.width * (u - self.u0) / self.period
        y = np.interp(v, self.v_tab, self.y_tab)
        return np.column_stack([x, y]) if self.axis == 0 else np.column_stack([y, x])

    def to_uv(self, xy: np.ndarray) -> np.ndarray:
        xy = np.atleast_2d(xy)
        x, y = (xy[:, 0], xy[:, 1]) if self.axis == 0 else (xy[:, 1], xy[:, 0])
        u = self.u0 + self.period * x / self.width
        v = np.interp(y, self.y_tab, self.v_tab)
        return np.column_stack([u, v]) if self.axis == 0 else np.column_stack([v, u])


def periodic_axis(model: BRepModel, face: int, loops) -> int | None:
    """The one UV direction a face is periodic in, read off its seam (the same node on both
    sides of the UV rectangle); ``None`` with no seam or seams both ways (a torus)."""
    seen: dict = {}
    axes = set()
    for uv, keys in loops:
        for p, k in zip(uv, keys):
            if k[0] != "v" and model.edges[k[0]].seam and not model.edges[k[0]].degenerate:
                if k in seen:
                    d = np.abs(p - seen[k])
                    if d.max() > 1e-9:
                        axes.add(int(np.argmax(d)))
                else:
                    seen[k] = p
    return axes.pop() if len(axes) == 1 else None
