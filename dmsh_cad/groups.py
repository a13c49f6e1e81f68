"""Named groups of faces, as the writers put them in files.

A mesh's faces go into groups by the names the CAD gave them (:attr:`QuadMesh.face_names`,
:attr:`QuadMesh.body_names`):

- every face is in exactly one *face group*: the faces with the same name make one group
  (two faces named ``inlet``: one group ``inlet`` holding both), and a face without a name
  is a group of its own, ``face_<id>``;
- every named body is a *body group* of its faces as well, on top (groups overlap there).

Only faces the mesh has count (a face skipped with ``on_error="skip"`` is in no group; a
group left without faces is not written). Groups come in a fixed order: face groups by their
lowest face id, then body groups in the order the CAD gave them.

The names are made safe for each format (:data:`GroupStyle`, :func:`safe_name`) and then
unique in the file: ``face_<id>`` of the unnamed faces first (so that they keep it), then
the face groups and the body groups in order, each taking its safe name or, where that is
taken (for Abaqus: in any case), the first of ``<name>_2``, ``<name>_3``, ... that is free.
Accents are dropped (``é`` -> ``e``); other characters a format cannot take become ``_``.
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from .mesh import QuadMesh

__all__ = ["GroupStyle", "FaceGroup", "face_groups", "safe_name", "ABAQUS_NAME_MAX", "NAME_MAX"]

#: how a format spells names: ``"gmsh"`` (a quoted string of printable ASCII without ``"``),
#: ``"abaqus"`` (letters, digits and ``_``, a letter first, case-insensitive), ``"field"``
#: (a VTK array name: letters, digits and ``_ . + -``)
GroupStyle = Literal["gmsh", "abaqus", "field"]
#: Abaqus (and CalculiX) take set names of up to 80 characters
ABAQUS_NAME_MAX = 80
#: the other formats take longer names; this keeps them readable in a solver's listing
NAME_MAX = 128
#: names the .inp writer uses for its own sets
_ABAQUS_RESERVED = ("NALL", "EALL")
_UNSAFE = {
    "gmsh": re.compile(r'[^\x20-\x7e]|"'),
    "abaqus": re.compile(r"[^A-Za-z0-9_]+"),
    "field": re.compile(r"[^A-Za-z0-9_.+\-]+"),
}


@dataclass(frozen=True)
class FaceGroup:
    """One group of faces as a file names it.

    Attributes:
        name: the name written (safe for the format, unique in the file).
        faces: sorted face ids.
        kind: ``"face"`` (an unnamed face, ``face_<id>``), ``"named"`` (the faces with one CAD
            name) or ``"body"`` (a named body's faces).
        cad_name: the CAD's name (None for ``"face"``).
    """

    name: str
    faces: tuple[int, ...]
    kind: Literal["face", "named", "body"]
    cad_name: str | None = None


def safe_name(name: str, style: GroupStyle) -> str:
    """``name`` as the format ``style`` can take it (see the module's docstring); ``"name"``
    where nothing of it is left (the caller makes it unique)."""
    folded = "".join(c for c in unicodedata.normalize("NFKD", name) if not unicodedata.combining(c))
    s = _UNSAFE[style].sub("_", folded).strip()
    if style != "gmsh":
        s = s.strip("_")
    if not re.search(r"[A-Za-z0-9]", s):
        s = "name"
    if style == "abaqus" and not s[0].isalpha():
        s = "n_" + s
    return s[: ABAQUS_NAME_MAX if style == "abaqus" else NAME_MAX]


def _taker(style: GroupStyle) -> Callable[[str], str]:
    """A function giving each name asked for a name no earlier call got (see the module)."""
    limit = ABAQUS_NAME_MAX if style == "abaqus" else NAME_MAX
    key = str.upper if style == "abaqus" else str
    taken = {key(n) for n in _ABAQUS_RESERVED} if style == "abaqus" else set()

    def take(base: str) -> str:
        name, k = base[:limit], 1
        while key(name) in taken:
            k += 1
            name = f"{base[: limit - len(str(k)) - 1]}_{k}"
        taken.add(key(name))
        return name

    return take


def face_groups(mesh: QuadMesh, style: GroupStyle) -> list[FaceGroup]:
    """The groups of ``mesh``'s faces, named for the format ``style`` (see the module)."""
    present = set(np.unique(mesh.face_ids).tolist())
    by_name: dict[str, list[int]] = {}
    for f, n in mesh.face_names.items():
        if f in present:
            by_name.setdefault(n, []).append(f)
    unnamed = sorted(present - {f for fs in by_name.values() for f in fs})
    take = _taker(style)
    groups = [FaceGroup(take(f"face_{f}"), (f,), "face") for f in unnamed]
    named = sorted(by_name.items(), key=lambda item: min(item[1]))
    groups += [
        FaceGroup(take(safe_name(n, style)), tuple(sorted(fs)), "named", n) for n, fs in named
    ]
    groups.sort(key=lambda g: g.faces[0])
    for n, fs in mesh.body_names.items():
        kept = tuple(f for f in fs if f in present)
        if kept:
            groups.append(FaceGroup(take(safe_name(n, style)), kept, "body", n))
    return groups
