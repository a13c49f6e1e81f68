"""The advancing-front meshing environment of the paper (section 3.1), as a Gymnasium env.

State: a counter-clockwise front (node ids) of the region still to mesh. Each step picks the
reference vertex of lowest priority S(v) (blacklisted vertices skipped), observes the 19-dim
polar state there, and applies the agent's hybrid action:

* type 0, stitching: a quad of four consecutive front vertices around v0 (the environment picks
  the better of ``(i-1, i, i+1, i+2)`` and ``(i-2, i-1, i, i+1)``); the front loses two nodes;
* type 1, creation: a new vertex at radius ``(z0 + 1) L_target`` and at ``z1`` across the wedge
  between v_L1 and v_R1; the quad ``(v_L1, v0, v_R1, new)`` replaces v0 by the new vertex.

A quad must be strictly convex, inside the current region and cross no front edge. Failures
count toward the repair loop (Algorithm 1). The episode ends with ``R_finish`` when four nodes are
left and they form a valid quad, with a penalty on an unrecoverable deadlock, and is truncated at
``max_steps``.

Played by the rule-based expert (``agents.mesher.expert``, ``mesh_polygon(method="expert")``)
and by the P-SAC agent (``agents.mesher.psac``; ``method="agent"``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import shapely
from gymnasium import spaces

from agents.geometry.loops import interior_angles, roll, signed_area
from agents.geometry.predicates import quad_is_valid
from agents.geometry.quality import scaled_jacobian

from . import reward as R
from .state import STATE_DIM, observe, wedge

__all__ = ["MeshEnv"]


class MeshEnv(gym.Env):
    """Advancing-front quad meshing of one simply connected region with an even node count.

    ``reset(options={"loops": [outer], "target_size": L})``; without options a random
    star-shaped domain is drawn from ``self.np_random``. ``area_weighted``: an element's quality
    reward weighted by ``min(1, area / L**2)`` (:func:`agents.envs.reward.step_reward`; the
    shipped agent was trained so, off by default as in the paper).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        max_steps: int = 2000,
        fail_threshold: int = 4,
        max_failures: int = 24,
        r_finish: float = 10.0,
        deadlock_penalty: float = -10.0,
        invalid_penalty: float = -1.0,
        alpha: float = 2.0,
        min_quality: float = 0.05,
        area_weighted: bool = False,
    ):
        self.max_steps = max_steps
        self.fail_threshold = fail_threshold
        self.max_failures = max_failures
        self.r_finish = r_finish
        self.deadlock_penalty = deadlock_penalty
        self.invalid_penalty = invalid_penalty
        self.alpha = alpha
        self.min_quality = min_quality
        self.area_weighted = area_weighted
        self.observation_space = spaces.Box(-1e3, 1e3, shape=(STATE_DIM,), dtype=np.float32)
        self.action_space = spaces.Tuple(
            (spaces.Discrete(2), spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32))
        )

    # -- setup ------------------------------------------------------------------------------
    def _random_domain(self) -> np.ndarray:
        n = 2 * int(self.np_random.integers(6, 20))
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        r = 1.0 + 0.25 * np.sin(int(self.np_random.integers(2, 5)) * t + self.np_random.uniform(0, 6))
        return np.column_stack([r * np.cos(t), r * np.sin(t)])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        loops = options.get("loops")
        outer = np.asarray(loops[0] if loops is not None else self._random_domain(), dtype=float)
        if len(loops or [0]) != 1:
            raise ValueError("MeshEnv meshes one simply connected loop (holes go to the hole agent)")
        if len(outer) % 2 or len(outer) < 4:
            raise ValueError("the loop needs an even number of at least 4 nodes")
        self.ccw_perm = np.arange(len(outer)) if signed_area(outer) > 0 else np.arange(len(outer))[::-1]
        self.points = [p for p in outer]
        self.n_boundary = len(outer)
        self.front = [int(i) for i in self.ccw_perm]
        le = np.linalg.norm(roll(outer, -1, axis=0) - outer, axis=1)
        self.L = float(options.get("target_size", le.mean()))
        self.quads: list[list[int]] = []
        self.valence = np.zeros(len(outer), dtype=np.int64).tolist()
        self.area0 = abs(signed_area(outer))
        self.domain = shapely.Polygon(outer)
        self.steps = 0
        self.c_fail = 0
        self.total_failures = 0
        self.streak = 0
        self.blacklist: dict[int, int] = {}
        self.strikes: dict[int, int] = {}
        self._moved = 0  # bumped when nodes move in place (repair), for the front cache
        self._cache: dict = {}
        self._select()
        return self._obs(), self._info()

    # -- helpers ----------------------------------------------------------------------------
    def _xy(self, ids) -> np.ndarray:
        return np.array([self.points[i] for i in ids], dtype=float)

    def _fx(self) -> np.ndarray:
        """The front's coordinates (read-only), cached until the front or the points change."""
        key = (tuple(self.front), len(self.points), self._moved)
        if self._cache.get("key") != key:
            f = self._xy(self.front)
            f.setflags(write=False)
            self._cache = {"key": key, "fx": f}
        return self._cache["fx"]

    def _region(self) -> shapely.Polygon:
        fx = self._fx()
        if "region" not in self._cache:
            self._cache["region"] = shapely.Polygon(fx)
        return self._cache["region"]

    def _region_buffered(self):
        region = self._region()
        if "buffered" not in self._cache:
            buf = region.buffer(1e-9 * self.L)
            shapely.prepare(buf)
            self._cache["buffered"] = buf
        return self._cache["buffered"]

    def _angles_lengths(self) -> tuple[np.ndarray, np.ndarray]:
        """The front's interior angles and edge lengths (edge k: k to k + 1), cached with it
        (the reward and the choice of the next reference vertex read the same front)."""
        f = self._fx()
        if "ang" not in self._cache:
            self._cache["ang"] = interior_angles(f)
            self._cache["le"] = np.linalg.norm(roll(f, -1, axis=0) - f, axis=1)
        return self._cache["ang"], self._cache["le"]

    def _select(self) -> None:
        ang, le = self._angles_lengths()
        mean_le = 0.5 * (le + roll(le, 1))
        original = np.array([i < self.n_boundary for i in self.front])
        s = R.priority_score(ang, mean_le, self.L, original=original)
        for k, node in enumerate(self.front):
            if self.blacklist.get(node, -1) >= self.steps:
                s[k] = np.inf
        if not np.isfinite(s).any():
            self.blacklist.clear()
            s = R.priority_score(ang, mean_le, self.L, original=original)
        self.ref = int(np.argmin(s))

    def _obs(self) -> np.ndarray:
        area = abs(signed_area(self._fx()))
        return observe(self._fx(), self.ref, self.L, area / self.area0, self._region())

    def _info(self) -> dict:
        n = len(self.front)
        return {
            "mask": np.array([n >= 6, n > 4]),
            "front": n,
            "quads": len(self.quads),
            "ref": self.ref,
        }

    def _front_edges(self):
        self._fx()
        if "edges" not in self._cache:
            f = self._cache["fx"]
            self._cache["edges"] = (f, roll(f, -1, axis=0))
        return self._cache["edges"]

    def _region_prepared(self):
        region = self._region()
        if "prepared" not in self._cache:
            shapely.prepare(region)
            self._cache["prepared"] = True
        return region

    def _valid(self, quad_xy: np.ndarray) -> bool:
        """Strictly convex (every corner's scaled Jacobian above ``min_quality``), inside the
        current region grown by 1e-9 of the target size, crossing no front edge.

        The region itself is tried first and the grown one (a GEOS buffer, the costliest part
        of a step) only where the quad is not inside the region as it is: a quad inside the
        region is inside the grown one, so the answer is the same."""
        if scaled_jacobian(quad_xy, np.array([[0, 1, 2, 3]]))[0] < self.min_quality:
            return False
        edges = self._front_edges()
        return quad_is_valid(quad_xy, self._region_prepared(), edges) or quad_is_valid(quad_xy, self._region_buffered(), edges)

    # -- the two action types ---------------------------------------------------------------
    def _stitch(self):
        n = len(self.front)
        i = self.ref
        best = None
        for start in (i - 1, i - 2):
            ids = [self.front[(start + k) % n] for k in range(4)]
            q = self._xy(ids)
            if self._valid(q):
                sj = scaled_jacobian(q, np.array([[0, 1, 2, 3]]))[0]
                if best is None or sj > best[0]:
                    best = (sj, start, ids)
        if best is None:
            return None
        _, start, ids = best
        drop = {(start + 1) % n, (start + 2) % n}
        self.front = [v for k, v in enumerate(self.front) if k not in drop]
        return ids, None

    def _create(self, z: np.ndarray):
        n = len(self.front)
        i = self.ref
        f = self._fx()
        v0 = f[i]
        frame, aR, aL = wedge(f, i, self._region())
        r = (float(z[0]) + 1.0) / 2.0 * self.alpha * self.L
        ang = aR + (aL - aR) * (float(z[1]) + 1.0) / 2.0
        p = v0 + frame.T @ np.array([r * np.cos(ang), r * np.sin(ang)])
        ids = [self.front[(i - 1) % n], self.front[i], self.front[(i + 1) % n]]
        q = np.vstack([self._xy(ids), p[None]])
        if r <= 1e-9 * self.L or not self._valid(q):
            return None
        new = len(self.points)
        self.points.append(p)
        self._moved += 1  # a new node (the expert may undo it and place another at this index)
        self.valence.append(0)
        self.front[i] = new
        return ids + [new], new

    # -- repair (Algorithm 1) ---------------------------------------------------------------
    def _snapshot(self):
        return [p.copy() for p in self.points], list(self.front)

    def _repair(self) -> bool:
        """Expansion of reflex generated vertices, constrained Laplacian, integrity check."""
        snap = self._snapshot()
        self._moved += 1
        n = len(self.front)
        f = self._fx()
        ang = interior_angles(f)
        shapely.prepare(self.domain)
        for k in range(n):  # stage 1: push generated reflex vertices toward their neighbours
            node = self.front[k]
            if node < self.n_boundary or ang[k] <= np.pi:
                continue
            ideal = 0.5 * (f[(k - 1) % n] + f[(k + 1) % n])
            cand = f[k] + 0.3 * (ideal - f[k])
            if shapely.contains_xy(self.domain, float(cand[0]), float(cand[1])):
                self.points[node] = cand
        nbrs: dict[int, set[int]] = {}
        for q in self.quads:
            for a, b in zip(q, q[1:] + q[:1]):
                nbrs.setdefault(a, set()).add(b)
                nbrs.setdefault(b, set()).add(a)
        for k in range(n):
            a, b = self.front[k], self.front[(k + 1) % n]
            nbrs.setdefault(a, set()).add(b)
            nbrs.setdefault(b, set()).add(a)
        pts = self.points
        moving = [(node, list(nb), 1.0 * len(nb)) for node, nb in nbrs.items() if node >= self.n_boundary]
        for _ in range(5):  # stage 2: constrained Laplacian of generated nodes
            for node, nb, k in moving:
                # the mean of the neighbours as numpy's mean adds them (in turn, then / k), in
                # floats: the same values, without an array per node
                sx, sy = pts[nb[0]]
                for j in nb[1:]:
                    sx += pts[j][0]
                    sy += pts[j][1]
                px, py = pts[node]
                cx, cy = px + 0.3 * (sx / k - px), py + 0.3 * (sy / k - py)
                if shapely.contains_xy(self.domain, float(cx), float(cy)):
                    pts[node] = np.array([cx, cy])
        self._moved += 1  # the nodes moved in place: the cached front is stale
        # stage 3: integrity
        ring = shapely.LinearRing(self._fx())
        qs = np.array(self.quads, dtype=np.int64).reshape(-1, 4)
        ok = ring.is_simple and abs(signed_area(self._fx())) > 1e-12 * self.area0
        if ok and len(qs):
            ok = scaled_jacobian(np.array(self.points), qs).min() > 0
        if not ok:
            self.points, self.front = snap
        self._moved += 1
        return bool(ok)

    # -- step -------------------------------------------------------------------------------
    def step(self, action):
        kind, z = int(action[0]), np.asarray(action[1], dtype=float)
        self.steps += 1
        n = len(self.front)
        done = None
        if kind == 0 and n >= 6:
            done = self._stitch()
        elif kind == 1:
            done = self._create(z)
        if done is None:
            return self._failed()
        ids, _new = done
        self.c_fail = 0
        self.streak = 0
        self.quads.append(ids)
        for v in ids:
            self.valence[v] += 1
        q = self._xy(ids)
        eta_e = R.element_quality(q)
        weight = min(1.0, abs(signed_area(q)) / self.L**2) if self.area_weighted else 1.0
        r = R.step_reward(eta_e, self._eta_b(ids), self._speed(q), R.valence_penalty([self.valence[v] for v in ids]), weight)
        terminated = False
        if len(self.front) == 4:
            if not self._valid(self._fx()):
                self._repair()  # the last four may only need their generated nodes relaxed
            if self._valid(self._fx()):
                self.quads.append(list(self.front))
                self.front = []
                r += self.r_finish
            else:
                r += self.deadlock_penalty
            terminated = True
        truncated = not terminated and self.steps >= self.max_steps
        if not terminated:
            self._select()
            obs = self._obs()
        else:
            obs = np.zeros(STATE_DIM, dtype=np.float32)
        info = self._info()
        info["finished"] = terminated and not self.front
        return obs, float(r), terminated, truncated, info

    def _failed(self):
        self.c_fail += 1
        self.streak += 1
        self.total_failures += 1
        node = self.front[self.ref]
        self.strikes[node] = self.strikes.get(node, 0) + 1
        if self.strikes[node] >= 2:
            self.blacklist[node] = self.steps + 5
            self.strikes[node] = 0
        r = self.invalid_penalty
        terminated = False
        if self.c_fail >= self.fail_threshold:
            if self._repair():
                self.c_fail = 0
            else:
                r += self.deadlock_penalty
                terminated = True
        if self.streak >= self.max_failures:  # consecutive failures, repairs notwithstanding
            r += self.deadlock_penalty
            terminated = True
        truncated = not terminated and self.steps >= self.max_steps
        self._select()
        info = self._info()
        info["finished"] = False
        return self._obs(), float(r), terminated, truncated, info

    def _eta_b(self, ids) -> float:
        n = len(self.front)
        if n < 3:
            return 1.0
        f = self._fx()
        ang, le = self._angles_lengths()
        ends = [k for k, v in enumerate(self.front) if v in (ids[0], ids[-1])]
        k0 = ends[0] if ends else 0
        near = [(k0 + d) % n for d in (-1, 0, 1, 2)]
        nb = [(k0 - 1) % n, (k0 + 1) % n]
        l_local = 0.5 * (le[k0] + le[(k0 - 1) % n])
        rho = R.narrowness_ratio(f, k0, nb, l_local)
        return R.phi_angle(ang[ends] if ends else ang[near]) * R.phi_narrow(rho) * R.phi_smooth(ang[near], le[near], self.L)

    def _speed(self, q: np.ndarray) -> float:
        area = abs(signed_area(q))
        return R.speed_penalty(area, 0.25 * self.L**2, 4.0 * self.L**2)

    # -- result -----------------------------------------------------------------------------
    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """``(points, quads)`` so far: the boundary nodes first, unchanged."""
        return np.array(self.points, dtype=float), np.array(self.quads, dtype=np.int64).reshape(-1, 4)
