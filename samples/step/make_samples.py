"""Write the CadQuery samples of this folder: bracket.step, cube.step, cylinder.step.

    python samples/step/make_samples.py
"""

from pathlib import Path

import cadquery as cq

HERE = Path(__file__).resolve().parent


def bracket() -> cq.Workplane:
    """An L-bracket with two holes in each leg and a fillet in the bend."""
    base = cq.Workplane("XY").box(60, 40, 6).translate((0, 0, 3))
    wall = cq.Workplane("XY").box(6, 40, 40).translate((-27, 0, 20))
    body = base.union(wall).edges("|Y").edges(cq.selectors.NearestToPointSelector((-24, 0, 6))).fillet(5)
    body = body.faces(">Z").workplane().pushPoints([(10, 10), (10, -10), (20, 0)]).hole(6)
    body = body.faces("<X").workplane(centerOption="CenterOfBoundBox").pushPoints([(0, 8), (0, -8)]).hole(5)
    return body


def main() -> None:
    cq.exporters.export(bracket(), str(HERE / "bracket.step"))
    cq.exporters.export(cq.Workplane().box(10, 10, 10), str(HERE / "cube.step"))
    cq.exporters.export(cq.Workplane().cylinder(20, 5), str(HERE / "cylinder.step"))


if __name__ == "__main__":
    main()
