"""Robustness sweep: 38 kinds of CAD shape through ``mesh_shape``, one table row each.

The shapes are made here with CadQuery/build123d to cover what real parts contain (spheres,
tori, cones with apexes, B-spline lofts and sweeps, fillets and shells, bolt-hole flanges,
intersecting pipes, twisted blades, assemblies of touching solids, open shells). Each row says
whether the mesh passed ``validate()``, whether it is watertight, its minimum and mean scaled
Jacobian, the share below 0.3 and the wall time, or the error it raised.

    python benchmarks/robustness.py [--only NAME ...] [--workers N] [--csv out.csv]
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
import traceback


def shapes():
    import cadquery as cq

    out = {}
    out["sphere"] = lambda: cq.Workplane().sphere(10)
    out["sphere_drilled"] = lambda: cq.Workplane().sphere(10).cut(cq.Workplane("YZ").circle(2.5).extrude(20, both=True))
    out["sphere_bore_off_seam"] = lambda: cq.Workplane().sphere(10).cut(cq.Workplane("XZ").circle(2.5).extrude(20, both=True))
    out["sphere_offaxis_hole"] = lambda: cq.Workplane().sphere(10).cut(cq.Workplane().center(4, 3).circle(1.5).extrude(20, both=True))
    out["sphere_hole_near_pole"] = lambda: cq.Workplane().sphere(10).cut(cq.Workplane().center(0, 1.5).circle(1).extrude(20))
    out["cone_narrow"] = lambda: cq.Workplane().add(cq.Solid.makeCone(1, 0, 3))
    out["closed_revolve_long"] = lambda: (
        cq.Workplane("XZ").spline([(0, 0), (2, 4), (2, 76), (0, 80)], includeCurrent=False).close()
        .revolve(360, (0, 0, 0), (0, 1, 0))
    )
    out["closed_revolve_peanut"] = lambda: (
        cq.Workplane("XZ").spline([(0, 0), (6, 5), (3, 12), (6, 19), (0, 24)], includeCurrent=False).close()
        .revolve(360, (0, 0, 0), (0, 1, 0))
    )
    out["dome_on_cylinder"] = lambda: cq.Workplane().cylinder(20, 8).faces(">Z").workplane().sphere(8, centered=(True, True, True)).union(cq.Workplane().cylinder(20, 8))
    out["drill_point_hole"] = lambda: _drill_point(cq)
    out["hemisphere"] = lambda: cq.Workplane().sphere(10).intersect(cq.Workplane().box(30, 30, 15, centered=(True, True, False)))
    out["torus"] = lambda: cq.Workplane().add(cq.Solid.makeTorus(10, 3))
    out["cone_apex"] = lambda: cq.Workplane().add(cq.Solid.makeCone(5, 0, 10))
    out["cone_frustum"] = lambda: cq.Workplane().add(cq.Solid.makeCone(6, 3, 8))
    out["capsule"] = lambda: (
        cq.Workplane().cylinder(20, 5).faces(">Z").edges().fillet(4.99).faces("<Z").edges().fillet(4.99)
    )
    out["filleted_box"] = lambda: cq.Workplane().box(20, 14, 8).edges().fillet(2)
    out["housing_shell"] = lambda: (
        cq.Workplane().box(40, 30, 20).edges("|Z").fillet(5).faces(">Z").shell(-2)
    )
    out["flange"] = lambda: (
        cq.Workplane().circle(30).circle(10).extrude(6)
        .faces(">Z").workplane().polarArray(21, 0, 360, 8).hole(5)
        .faces(">Z").edges("not(%LINE)").chamfer(0.8)
    )
    out["pipe_tee"] = lambda: (
        cq.Workplane("XY").cylinder(40, 6).union(cq.Workplane("YZ").cylinder(40, 6))
        .cut(cq.Workplane("XY").cylinder(40, 5)).cut(cq.Workplane("YZ").cylinder(40, 5))
    )
    out["pipe_tee_fillet"] = lambda: (
        cq.Workplane("XY").cylinder(40, 6).union(cq.Workplane("YZ").cylinder(30, 4).translate((0, 0, 0)))
        .edges(cq.selectors.BoxSelector((-7, -7, -7), (7, 7, 7))).fillet(1.5)
    )
    out["vase_revolve"] = lambda: (
        cq.Workplane("XZ").spline([(0, 0), (8, 2), (5, 10), (9, 18), (3, 20)], includeCurrent=False)
        .lineTo(0, 20).close().revolve(360, (0, 0, 0), (0, 1, 0))
    )
    out["loft_circle_rect"] = lambda: (
        cq.Workplane().rect(20, 12).workplane(offset=15).circle(6).loft()
    )
    out["spring_sweep"] = lambda: (
        cq.Workplane("XZ").center(8, 0).circle(1.2).sweep(
            cq.Workplane().add(cq.Wire.makeHelix(6, 18, 8)), isFrenet=True)
    )
    out["impeller"] = lambda: _impeller(cq)
    out["gear"] = lambda: _gear(cq)
    out["ellipsoid"] = lambda: cq.Workplane().add(
        cq.Solid.makeSphere(5).transformGeometry(cq.Matrix([[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0.7, 0]]))
    )
    out["countersunk_plate"] = lambda: (
        cq.Workplane().box(40, 20, 5).faces(">Z").workplane()
        .rarray(12, 10, 3, 2).cskHole(3, 6, 90)
    )
    out["counterbored_plate"] = lambda: (
        cq.Workplane().box(40, 20, 6).faces(">Z").workplane().rarray(14, 8, 3, 2).cboreHole(3, 6, 2)
    )
    out["assembly_touching"] = lambda: cq.Workplane().add(
        cq.Compound.makeCompound([cq.Solid.makeBox(10, 10, 10), cq.Solid.makeBox(10, 10, 10, cq.Vector(10, 0, 0)),
                                  cq.Solid.makeCylinder(3, 8, cq.Vector(5, 5, 10))])
    )
    out["open_face"] = lambda: cq.Workplane().add(
        cq.Face.makeFromWires(cq.Wire.makeCircle(10, cq.Vector(0, 0, 0), cq.Vector(0, 0, 1)),
                              [cq.Wire.makeCircle(3, cq.Vector(2, 0, 0), cq.Vector(0, 0, -1))])
    )
    out["bspline_patch"] = lambda: cq.Workplane().add(
        cq.Face.makeSplineApprox([[cq.Vector(x, y, 2 * math.sin(x / 4) * math.cos(y / 5)) for x in range(0, 21, 2)]
                                  for y in range(0, 21, 2)])
    )
    out["knob"] = lambda: (
        cq.Workplane().circle(12).extrude(8).faces(">Z").edges().fillet(3)
        .faces("<Z").workplane().hole(4, 6)
        .cut(cq.Workplane().polarArray(12, 0, 360, 10).circle(1.5).extrude(8))
    )
    out["bracket_fillets"] = lambda: (
        cq.Workplane().box(40, 30, 4).faces(">Z").workplane().center(-17, 0).rect(6, 30).extrude(25)
        .edges("|Y").fillet(1.5).faces(">Z").workplane().hole(4)
    )
    out["hollow_sphere"] = lambda: cq.Workplane().sphere(10).cut(cq.Workplane().sphere(8))
    out["revolve_270"] = lambda: (
        cq.Workplane("XZ").moveTo(3, 0).lineTo(8, 0).threePointArc((10, 4), (8, 8)).lineTo(3, 8).close()
        .revolve(270, (0, 0, 0), (0, 1, 0))
    )
    out["dome_partial_revolve"] = lambda: (
        cq.Workplane("XZ").moveTo(0, 0).lineTo(8, 0).threePointArc((5.66, 5.66), (0, 8)).close()
        .revolve(200, (0, 0, 0), (0, 1, 0))
    )
    out["bottle"] = lambda: (
        cq.Workplane().circle(10).extrude(30).faces(">Z").workplane().circle(4).extrude(8)
        .faces("<Z").edges().fillet(2).faces(">Z").shell(-1)
    )
    out["spline_sweep_rect"] = lambda: (
        cq.Workplane("YZ").rect(2, 1).sweep(
            cq.Workplane("XY").spline([(0, 0), (10, 5), (20, -3), (30, 2)], includeCurrent=False))
    )
    return out


def _drill_point(cq):
    """A block with a blind hole that ends in a 118-degree drill point (a cone with an apex)."""
    r, depth = 3.0, 8.0
    tip = r / math.tan(math.radians(59))
    prof = cq.Workplane("XZ").polyline([(0, 0), (r, 0), (r, -depth), (0, -depth - tip)]).close()
    return cq.Workplane().box(20, 20, 12).translate((0, 0, -6)).cut(prof.revolve(360, (0, 0, 0), (0, 1, 0)))


def _impeller(cq):
    hub = cq.Workplane().circle(8).extrude(10).faces(">Z").edges().fillet(2).faces(">Z").workplane().hole(4)
    blades = None
    for k in range(6):
        a = k * 60
        w1 = cq.Workplane().transformed(rotate=(0, 0, a)).center(14, 0).rect(12, 1.2)
        blade = w1.workplane(offset=8).transformed(rotate=(0, 0, 20)).rect(10, 1.0).loft()
        blades = blade if blades is None else blades.union(blade)
    return hub.union(blades)


def _gear(cq, teeth=18, m=2.0):
    pts = []
    r_out, r_in = m * (teeth + 2) / 2, m * (teeth - 2.5) / 2
    for k in range(teeth):
        a0 = 2 * math.pi * k / teeth
        for da, r in ((0.0, r_in), (0.18, r_out), (0.32, r_out), (0.5, r_in)):
            a = a0 + da * 2 * math.pi / teeth
            pts.append((r * math.cos(a), r * math.sin(a)))
    return cq.Workplane().polyline(pts).close().extrude(6).faces(">Z").workplane().hole(8)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--method", default="auto")
    ap.add_argument("--csv")
    a = ap.parse_args(argv)
    import dmsh_cad

    rows = []
    for name, make in shapes().items():
        if a.only and name not in a.only:
            continue
        row = {"shape": name}
        try:
            obj = make()
            t = time.perf_counter()
            mesh = dmsh_cad.mesh_shape(obj, method=a.method, workers=a.workers)
            row["s"] = round(time.perf_counter() - t, 2)
            q = mesh.quality()
            row.update(faces=mesh.info["faces"], quads=len(mesh.quads), min=round(q["min"], 3),
                       mean=round(q["mean"], 3), below03=round(q.get("below_0.3", float("nan")), 4))
            try:
                mesh.validate()
                row["valid"] = "yes"
            except Exception as exc:  # noqa: BLE001
                row["valid"] = f"NO: {exc}"[:80]
            try:
                mesh.validate(closed=True)
                row["watertight"] = "yes"
            except Exception:  # noqa: BLE001
                row["watertight"] = "no"
            worst = min(mesh.info["blocks"], key=lambda b: b.get("min_quality_3d", 1))
            row["worst_face"] = f"{worst['face']}:{worst['method']}:{worst.get('min_quality_3d', 0):.3f}"
        except Exception as exc:  # noqa: BLE001
            row["error"] = f"{type(exc).__name__}: {exc}"[:120]
            if "-v" in sys.argv:
                traceback.print_exc()
        rows.append(row)
        print("  ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    if a.csv:
        keys = sorted({k for r in rows for k in r}, key=lambda k: list(rows[0]).index(k) if k in rows[0] else 99)
        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
