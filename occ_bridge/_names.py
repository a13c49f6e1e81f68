"""Names of faces and bodies from the CAD: STEP files (XCAF labels), build123d and CadQuery
objects, and through a Boolean fragment.

A name is matched to the faces of the shape it comes with by shape identity, never by position
or geometry: a face of the shape is the named face when it has the same ``TShape`` (the kernel's
shared topology) and, where that ``TShape`` is used more than once (a part placed twice in an
assembly), the same placement. What a name covers:

- a label whose shape is a face names that face (its own name, :attr:`ShapeNames.faces`);
- a label whose shape is a solid, shell, compsolid or compound names a *body*: all its faces
  (:attr:`ShapeNames.bodies`). A face of a named body keeps its own name, or none: it is
  reported in the body's group, not renamed after it;
- an assembly's own name names nothing (its parts are the bodies); an instance of a part takes
  the instance's name, else the part's (STEP: the NAUO's name, else the product's).

The first name a face gets wins (label order: the file's, the object tree's).
"""

from __future__ import annotations

import re
from typing import Any

from .model import ShapeNames

__all__ = [
    "PLACEHOLDER",
    "real_name",
    "FaceLookup",
    "NameCollector",
    "step_names",
    "is_assembly",
    "object_names",
    "carried_names",
]

#: names that say "no name": empty, ``NONE``/``NULL`` (what many STEP writers put in every
#: entity), a bare shape type (XCAF's name for an unnamed label), XCAF's reference auto-names
#: (``=>[0:1:1:2]``), STEP's instance ids (``NAUO1``), the product name OCC's STEP writer gives
#: an unnamed shape (``Open CASCADE STEP translator 7.9 1``) and CadQuery's uuid for an
#: assembly node added without a name
PLACEHOLDER = re.compile(
    r"(?is)\s*(?:|none|null|shape|compound|compsolid|solid|shell|face|wire|edge|vertex"
    r"|=>\[[\d:]*\]|nauo\d*|open[\s_]cascade[\s_]step[\s_]translator(?:[\s_].*)?"
    r"|[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12})\s*"
)
_TRSF_TOL = 1e-9  # placements equal up to this, relative to the translation's size


def real_name(name: Any) -> str | None:
    """``name`` stripped, or None where it is not a string or is a :data:`PLACEHOLDER`."""
    if not isinstance(name, str) or PLACEHOLDER.fullmatch(name):
        return None
    return name.strip()


def _same_placement(a, b) -> bool:
    """Two ``gp_Trsf`` equal up to :data:`_TRSF_TOL`."""
    va = [a.Value(r, c) for r in (1, 2, 3) for c in (1, 2, 3, 4)]
    vb = [b.Value(r, c) for r in (1, 2, 3) for c in (1, 2, 3, 4)]
    scale = 1.0 + max(abs(v) for v in va[3::4] + vb[3::4])
    return all(abs(x - y) <= _TRSF_TOL * scale for x, y in zip(va, vb))


class FaceLookup:
    """The faces of a shape by identity, indexed as :func:`occ_bridge.extract_model` indexes
    them (``TopExp.MapShapes`` order, from 0)."""

    def __init__(self, shape) -> None:
        from OCP.TopAbs import TopAbs_FACE
        from OCP.TopExp import TopExp
        from OCP.TopLoc import TopLoc_Location
        from OCP.TopTools import TopTools_IndexedMapOfShape

        self._faces = TopTools_IndexedMapOfShape()
        TopExp.MapShapes_s(shape, TopAbs_FACE, self._faces)
        self._bare = TopTools_IndexedMapOfShape()  # each TShape once, unplaced
        self._uses: dict[int, list[int]] = {}  # its index there -> the faces using it
        for i in range(1, self._faces.Extent() + 1):
            k = self._bare.Add(self._faces.FindKey(i).Located(TopLoc_Location()))
            self._uses.setdefault(k, []).append(i - 1)

    def __len__(self) -> int:
        return self._faces.Extent()

    def face(self, index: int):
        """The face at ``index`` (from 0)."""
        return self._faces.FindKey(index + 1)

    def find(self, face, placement) -> list[int]:
        """Indices of the faces that are ``face`` placed by ``placement`` (a ``TopLoc_Location``
        applied on top of the face's own location): its ``TShape``, and where the shape uses
        that ``TShape`` more than once, the same placement."""
        from OCP.TopLoc import TopLoc_Location

        k = self._bare.FindIndex(face.Located(TopLoc_Location()))
        uses = self._uses.get(k, []) if k else []
        if len(uses) < 2:
            return list(uses)
        want = placement.Multiplied(face.Location()).Transformation()
        return [i for i in uses if _same_placement(self.face(i).Location().Transformation(), want)]

    def faces_of(self, shape, placement) -> list[int]:
        """Sorted indices of the faces of ``shape`` (a solid, shell, compound, ...) placed by
        ``placement``."""
        from OCP.TopAbs import TopAbs_FACE
        from OCP.TopExp import TopExp_Explorer

        out: set[int] = set()
        ex = TopExp_Explorer(shape, TopAbs_FACE)
        while ex.More():
            out.update(self.find(ex.Current(), placement))
            ex.Next()
        return sorted(out)


class NameCollector:
    """Gathers names onto the faces of one shape (a :class:`FaceLookup`); :meth:`result` is
    the :class:`ShapeNames`."""

    def __init__(self, shape) -> None:
        self.lookup = FaceLookup(shape)
        self._faces: dict[int, str] = {}
        self._bodies: dict[str, set[int]] = {}

    def name(self, name: str | None, shape, placement) -> None:
        """``shape`` (placed by ``placement``) is called ``name``: a face gets it as its own
        name (unless it has one), any other shape with faces as a body name. Edges, wires,
        vertices and None names are ignored."""
        from OCP.TopAbs import (
            TopAbs_COMPOUND,
            TopAbs_COMPSOLID,
            TopAbs_FACE,
            TopAbs_SHELL,
            TopAbs_SOLID,
        )

        if name is None or shape is None or shape.IsNull():
            return
        kind = shape.ShapeType()
        if kind == TopAbs_FACE:
            for i in self.lookup.find(shape, placement):
                self._faces.setdefault(i, name)
        elif kind in (TopAbs_SOLID, TopAbs_SHELL, TopAbs_COMPSOLID, TopAbs_COMPOUND):
            faces = self.lookup.faces_of(shape, placement)
            if faces:
                self._bodies.setdefault(name, set()).update(faces)

    def result(self) -> ShapeNames:
        return ShapeNames(
            faces=dict(sorted(self._faces.items())),
            bodies={n: tuple(sorted(fs)) for n, fs in self._bodies.items()},
        )


# -- STEP: the labels of an XCAF document ----------------------------------------------------
def _label_name(label) -> str | None:
    from OCP.TDataStd import TDataStd_Name

    attr = TDataStd_Name()
    if not label.FindAttribute(TDataStd_Name.GetID_s(), attr):
        return None
    return real_name(attr.Get().ToExtString())


def _labels(seq) -> list:
    return [seq.Value(i) for i in range(1, seq.Length() + 1)]


def _walk_label(col: NameCollector, label, placement, instance: str | None) -> None:
    """Name what ``label`` holds: an instance (a reference, placed), an assembly (its
    components), or a part (its own name, the names of its sub-shape labels)."""
    from OCP.TDF import TDF_Label, TDF_LabelSequence
    from OCP.XCAFDoc import XCAFDoc_ShapeTool as Tool

    if Tool.IsReference_s(label):
        part = TDF_Label()
        if Tool.GetReferredShape_s(label, part):
            _walk_label(
                col, part, placement.Multiplied(Tool.GetLocation_s(label)), _label_name(label)
            )
        return
    if Tool.IsAssembly_s(label):
        comps = TDF_LabelSequence()
        Tool.GetComponents_s(label, comps)
        for comp in _labels(comps):
            _walk_label(col, comp, placement, None)
        return
    col.name(instance or _label_name(label), Tool.GetShape_s(label), placement)
    subs = TDF_LabelSequence()
    Tool.GetSubShapes_s(label, subs)
    for sub in _labels(subs):
        col.name(_label_name(sub), Tool.GetShape_s(sub), placement)


def step_names(shape_tool, shape) -> ShapeNames:
    """The names of an XCAF document (``XCAFDoc_ShapeTool`` of a STEP file read with
    ``STEPCAFControl_Reader``, names and sub-shape names on) on the faces of ``shape``, the
    reader's ``OneShape()``: its free shapes walked with their placements."""
    from OCP.TDF import TDF_LabelSequence
    from OCP.TopLoc import TopLoc_Location

    col = NameCollector(shape)
    free = TDF_LabelSequence()
    shape_tool.GetFreeShapes(free)
    for label in _labels(free):
        _walk_label(col, label, TopLoc_Location(), None)
    return col.result()


# -- build123d and CadQuery objects ------------------------------------------------------------
def _walk_object(col: NameCollector, node: Any, placement) -> None:
    """A build123d (or CadQuery) shape: its ``label``, then its ``children`` (a build123d
    compound's), which sit inside it, under its location."""
    from OCP.TopoDS import TopoDS_Shape

    wrapped = getattr(node, "wrapped", None)
    if not isinstance(wrapped, TopoDS_Shape):
        return
    col.name(real_name(getattr(node, "label", None)), wrapped, placement)
    children = getattr(node, "children", ())
    if isinstance(children, (list, tuple)) and children:
        inner = placement.Multiplied(wrapped.Location())
        for child in children:
            _walk_object(col, child, inner)


def _walk_assembly(col: NameCollector, assy: Any, placement) -> None:
    """A CadQuery ``Assembly`` as its ``toCompound()`` places it: a node's name names its
    shapes (a part), the names given with ``addSubshape`` name their faces."""
    inner = placement.Multiplied(assy.loc.wrapped)
    name = real_name(assy.name)
    for shape in assy.shapes:
        col.name(name, shape.wrapped, inner)
    # CadQuery keeps these in an attribute of its own (no public accessor in 2.x)
    for sub, sub_name in getattr(assy, "_subshape_names", {}).items():
        col.name(real_name(sub_name), getattr(sub, "wrapped", None), inner)
    for child in assy.children:
        _walk_assembly(col, child, inner)


def is_assembly(obj: Any) -> bool:
    """A CadQuery ``Assembly`` (duck-typed: a tree of located, named shapes)."""
    return all(hasattr(obj, a) for a in ("toCompound", "children", "loc", "shapes", "name"))


def object_names(obj: Any, shape) -> ShapeNames:
    """The labels of a build123d shape (and its compound children), a build123d ``BuildPart``,
    a CadQuery Workplane's shapes or a CadQuery ``Assembly`` (node names, ``addSubshape``
    names) on the faces of ``shape``, what :func:`occ_bridge.load_shape` made of ``obj``."""
    from OCP.TopLoc import TopLoc_Location

    col = NameCollector(shape)
    if is_assembly(obj):
        _walk_assembly(col, obj, TopLoc_Location())
        return col.result()
    if hasattr(obj, "vals") and hasattr(obj, "toOCC"):  # cq.Workplane
        nodes = obj.vals()
    elif hasattr(obj, "part") and not hasattr(obj, "wrapped"):  # build123d BuildPart
        nodes = [obj.part]
    else:
        nodes = [obj]
    for node in nodes:
        _walk_object(col, node, TopLoc_Location())
    return col.result()


# -- through a Boolean fragment --------------------------------------------------------------------
def carried_names(names: ShapeNames, before, after, history) -> ShapeNames:
    """``names`` on the faces of ``before`` moved onto the faces of ``after``, the result of a
    Boolean operation whose history is ``history`` (``BRepAlgoAPI_BuilderAlgo``): a face that is
    split names all its pieces; a face kept as it is, itself; a deleted face nothing."""
    from OCP.TopLoc import TopLoc_Location

    old, new, here = FaceLookup(before), FaceLookup(after), TopLoc_Location()

    def images(i: int) -> list[int]:
        face = old.face(i)
        pieces = list(history.Modified(face))
        if not pieces and not history.IsDeleted(face):
            pieces = [face]
        return sorted({j for p in pieces for j in new.find(p, here)})

    faces: dict[int, str] = {}
    for i, n in names.faces.items():  # the first name wins, as when they were read
        for j in images(i):
            faces.setdefault(j, n)
    bodies = {
        n: tuple(sorted({j for i in fs for j in images(i)})) for n, fs in names.bodies.items()
    }
    return ShapeNames(
        faces=dict(sorted(faces.items())), bodies={n: fs for n, fs in bodies.items() if fs}
    )
