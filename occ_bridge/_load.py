"""Loading shapes, and the names their CAD gave their faces and bodies: STEP files (read in a
forked child, so that a crash of the kernel's reader is an error, not the death of the caller),
CadQuery and build123d objects; and the Boolean fragment of touching bodies.
"""

from __future__ import annotations

import json
import os
from os import PathLike
from pathlib import Path
from typing import Any

from ._names import FaceLookup, carried_names, is_assembly, object_names, step_names
from ._occ import OccError
from .model import NamedShape, ShapeNames

__all__ = [
    "load_step",
    "load_step_named",
    "load_shape",
    "load_shape_named",
    "fragment",
    "fragment_named",
]

#: XCAF reads the names of faces (sub-shapes) only with this parameter set; it is read when
#: the file is, and set back right after
_SUBSHAPE_NAMES = "read.stepcaf.subshapes.name"


def load_step(path: str | PathLike, *, isolated: bool = True):
    """Read a STEP file into one ``TopoDS_Shape`` (all roots, as a compound when several).

    The shape of :func:`load_step_named`, without the names.

    Raises:
        OccError: no such file, not STEP, unreadable, no shape in it, or the reader crashed.
    """
    return load_step_named(path, isolated=isolated).shape


def load_step_named(path: str | PathLike, *, isolated: bool = True) -> NamedShape:
    """Read a STEP file: its shape (all roots, as a compound when several) and the names of
    its faces and bodies (:class:`ShapeNames`, by face index of the shape).

    The file is read through XCAF (``STEPCAFControl_Reader``, names on, colours, layers,
    properties and PMI off); the shape is the reader's ``OneShape()``, the same shape the plain
    STEP reader gives. A damaged file can crash the kernel's reader outright (a segmentation
    fault in the transfer of a file with missing or garbled entities). With ``isolated`` (the
    default, where the system can fork) the file is read and transferred in a forked child,
    which hands the shape back in OCC's exact binary format (``BinTools``; a few milliseconds
    even for large parts) and the names beside it in JSON, keyed by face index in the shape it
    hands back (``BinTools`` keeps the topology and its order, so the indices are this
    process's too; the face count is checked). So such a crash becomes an :class:`OccError`
    here, not the death of the caller.

    Raises:
        OccError: no such file, not STEP, unreadable, no shape in it, or the reader crashed.
    """
    path = Path(path)
    if not path.is_file():
        raise OccError(f"no such file: {path}")
    with open(path, "rb") as fh:
        head = fh.read(64)
    if b"ISO-10303-21" not in head:
        raise OccError(f"{path.name} is not a STEP file (no ISO-10303-21 header)")
    if isolated and hasattr(os, "fork"):
        return _read_step_isolated(path)
    return _read_step(path)


def _read_step(path: Path) -> NamedShape:
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFApp import XCAFApp_Application
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    reader = STEPCAFControl_Reader()  # (registers the STEP parameters)
    reader.SetNameMode(True)
    for mode in (
        reader.SetColorMode,
        reader.SetLayerMode,
        reader.SetPropsMode,
        reader.SetGDTMode,
        reader.SetMatMode,
        reader.SetViewMode,
    ):
        mode(False)
    before = Interface_Static.IVal_s(_SUBSHAPE_NAMES)
    Interface_Static.SetIVal_s(_SUBSHAPE_NAMES, 1)
    try:
        status = reader.ReadFile(str(path))
    finally:
        Interface_Static.SetIVal_s(_SUBSHAPE_NAMES, before)
    if status != IFSelect_RetDone:
        raise OccError(f"cannot read {path.name} as STEP")
    doc = TDocStd_Document(TCollection_ExtendedString("MDTV-XCAF"))
    XCAFApp_Application.GetApplication_s().InitDocument(doc)
    reader.Transfer(doc)
    shape = reader.ChangeReader().OneShape()
    if shape is None or shape.IsNull():
        raise OccError(f"{path.name} holds no shape")
    return NamedShape(shape, step_names(XCAFDoc_DocumentTool.ShapeTool_s(doc.Main()), shape))


def _names_to_json(names: ShapeNames, faces: int) -> str:
    return json.dumps(
        {
            "faces": faces,
            "names": {str(i): n for i, n in names.faces.items()},
            "bodies": [[n, list(fs)] for n, fs in names.bodies.items()],
        }
    )


def _names_from_json(text: str, faces: int, what: str) -> ShapeNames:
    data = json.loads(text)
    if data["faces"] != faces:  # BinTools keeps the topology: this would be a bug, not bad input
        raise OccError(f"the shape of {what} came back with {faces} faces, not {data['faces']}")
    return ShapeNames(
        faces={int(i): n for i, n in data["names"].items()},
        bodies={n: tuple(fs) for n, fs in data["bodies"]},
    )


def _read_step_to(path: str, out: str) -> None:
    """The forked child's work: read ``path``, write the shape to ``out`` (BinTools) and its
    names to ``out + ".names"`` (JSON), or the reason it cannot to ``out + ".error"``; never a
    traceback (the parent says what happened)."""
    code = 0
    try:
        # the reader's own messages (shape fixes that failed, in colour) go to stdout: the
        # parent reports what matters in one line
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        from OCP.BinTools import BinTools

        named = _read_step(Path(path))
        Path(out + ".names").write_text(_names_to_json(named.names, len(FaceLookup(named.shape))))
        if not BinTools.Write_s(named.shape, out + ".part"):
            raise OccError(f"cannot hand the shape of {Path(path).name} back from the reader")
        os.replace(out + ".part", out)
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which raises it
        code = 130 if isinstance(exc, KeyboardInterrupt) else 1
        try:
            Path(out + ".error").write_text(
                str(exc) if isinstance(exc, OccError) else f"{type(exc).__name__}: {exc}"
            )
        except OSError:
            pass
    finally:
        os._exit(code)  # nothing of the parent's (atexit, pools, buffers) runs in the child


def _read_step_isolated(path: Path) -> NamedShape:
    import multiprocessing
    import signal
    import tempfile

    from OCP.BinTools import BinTools
    from OCP.TopoDS import TopoDS_Shape

    with tempfile.TemporaryDirectory(prefix="dmsh_cad-step.") as folder:
        out = os.path.join(folder, "shape.bin")
        child = multiprocessing.get_context("fork").Process(
            target=_read_step_to, args=(str(path), out), daemon=True
        )
        child.start()
        try:
            child.join()
        finally:
            if child.is_alive():  # interrupted while it reads: it goes with us
                child.kill()
                child.join()
        if child.exitcode == 130:
            raise KeyboardInterrupt
        if os.path.exists(out + ".error"):
            raise OccError(Path(out + ".error").read_text())
        if child.exitcode != 0 or not os.path.exists(out):
            code = child.exitcode
            how = (
                f"signal {signal.Signals(-code).name}"
                if code is not None and code < 0
                else f"exit code {code}"
            )
            raise OccError(
                f"the CAD kernel crashed reading {path.name} ({how}): the file is damaged"
            )
        shape = TopoDS_Shape()
        BinTools.Read_s(shape, out)
        if shape.IsNull():
            raise OccError(f"{path.name} holds no shape")
        names = _names_from_json(
            Path(out + ".names").read_text(), len(FaceLookup(shape)), path.name
        )
    return NamedShape(shape, names)


def load_shape(obj: Any):
    """A ``TopoDS_Shape`` from a TopoDS shape, a CadQuery Workplane/Shape/Assembly or a
    build123d shape (the shape of :func:`load_shape_named`)."""
    from OCP.TopoDS import TopoDS_Shape

    if isinstance(obj, TopoDS_Shape):
        shape = obj
    elif hasattr(obj, "wrapped") and isinstance(obj.wrapped, TopoDS_Shape):  # cq / build123d
        shape = obj.wrapped
    elif hasattr(obj, "vals") and hasattr(obj, "toOCC"):  # cq.Workplane
        vals = [v for v in obj.vals() if hasattr(v, "wrapped")]
        if not vals:
            raise OccError("the Workplane holds no shape")
        if len(vals) == 1:
            shape = vals[0].wrapped
        else:
            import cadquery as cq

            shape = cq.Compound.makeCompound(vals).wrapped
    elif hasattr(obj, "part") and hasattr(obj.part, "wrapped"):  # build123d BuildPart
        shape = obj.part.wrapped
    elif is_assembly(obj):  # cq.Assembly: its parts where its locations put them
        shape = obj.toCompound().wrapped
    else:
        raise OccError(f"cannot mesh an object of type {type(obj).__name__}")
    if shape is None or shape.IsNull():
        raise OccError("the shape is empty")
    return shape


def load_shape_named(obj: Any) -> NamedShape:
    """The shape of :func:`load_shape` and the names its object gives its faces and bodies:
    the ``label`` of a build123d shape and of its compound's children (a labelled face names
    itself, a labelled solid, shell or compound is a body), the names of a CadQuery
    ``Assembly``'s parts and the face names given with ``Assembly.addSubshape``. A bare
    TopoDS shape and CadQuery shapes without labels have none."""
    shape = load_shape(obj)
    return NamedShape(shape, object_names(obj, shape))


def _bodies(shape) -> list:
    """The pieces of ``shape`` a Boolean fragment works on: its solids, the shells that belong
    to no solid and the faces that belong to no shell."""
    from OCP.TopAbs import TopAbs_FACE, TopAbs_SHELL, TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    pieces = []
    for kind, above in (
        (TopAbs_SOLID, None),
        (TopAbs_SHELL, TopAbs_SOLID),
        (TopAbs_FACE, TopAbs_SHELL),
    ):
        ex = TopExp_Explorer(shape, kind) if above is None else TopExp_Explorer(shape, kind, above)
        while ex.More():
            pieces.append(ex.Current())
            ex.Next()
    return pieces


def _fuse(shape, tolerance: float):
    """The general fuse of :func:`fragment`: ``(result, builder)``, ``(shape, None)`` for a
    shape of one body."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_BuilderAlgo
    from OCP.TopTools import TopTools_ListOfShape

    pieces = _bodies(shape)
    if len(pieces) < 2:
        return shape, None
    args = TopTools_ListOfShape()
    for piece in pieces:
        args.Append(piece)
    fuse = BRepAlgoAPI_BuilderAlgo()
    fuse.SetArguments(args)
    fuse.SetRunParallel(False)  # the pipeline runs its own workers
    fuse.SetNonDestructive(True)  # the caller's shape is left as it was
    if tolerance > 0:
        fuse.SetFuzzyValue(float(tolerance))
    fuse.Build()
    if not fuse.IsDone():
        raise OccError(f"the fragment of {len(pieces)} bodies failed in the CAD kernel")
    out = fuse.Shape()
    if out is None or out.IsNull():
        raise OccError("the fragment of the bodies is empty")
    return out, fuse


def fragment(shape, tolerance: float = 0.0):
    """Touching and overlapping bodies of ``shape`` cut along one another by the kernel's
    general fuse (``BRepAlgoAPI_BuilderAlgo``, what Gmsh's ``BooleanFragments`` does): a face
    two solids share comes back as one face of both, so it is meshed once and its nodes are
    shared. ``tolerance`` > 0 also joins bodies that gap or overlap by up to that distance (the
    fuzzy option). A shape of one body comes back as it is.

    Raises:
        OccError: the kernel reports an error in the fuse.
    """
    return _fuse(shape, tolerance)[0]


def fragment_named(named: NamedShape, tolerance: float = 0.0) -> NamedShape:
    """:func:`fragment` of ``named.shape``, its names carried along the fuse's history: a face
    cut into pieces names every piece, a body names its faces' pieces (a face two bodies share
    afterwards is in both).

    Raises:
        OccError: the kernel reports an error in the fuse.
    """
    out, fuse = _fuse(named.shape, tolerance)
    if fuse is None:
        return named
    return NamedShape(out, carried_names(named.names, named.shape, out, fuse))
