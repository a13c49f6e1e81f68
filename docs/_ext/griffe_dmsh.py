"""Griffe extension for the documentation site: this project's docstrings as mkdocstrings reads them.

Loaded by ``mkdocs.yml`` (``plugins: mkdocstrings: handlers: python: options: extensions``).
It does two things to the packages of the project (:data:`PROJECT`) once griffe has loaded them:

1. **Lazy exports.** ``dmsh_cad/__init__.py`` imports its entry points on first use (a
   module-level ``__getattr__`` over the mapping ``_LAZY``: name -> submodule), which static
   analysis does not see. Each name of ``_LAZY`` becomes an alias of the package
   (``dmsh_cad.mesh_step`` -> ``dmsh_cad.surface.mesh_step``), as it is at run time, so the
   API page can document ``dmsh_cad.mesh_step`` under its public name.

2. **Sphinx roles as cross-references.** The docstrings are Google style, and name other objects
   with Sphinx roles (``:func:`mesh_model```, ``:class:`QuadMesh```, ``:mod:`dmsh_cad.layout```,
   ``:meth:`QuadMesh.validate```, ``:data:`AUTO_ORDER```), which Markdown does not know. Each
   role's target is resolved as Python would resolve the name in the docstring's scope (the
   object's members, then its parents': the module's own names and imports); a target that
   starts with a package of the project is taken as a full path. Then:

   - found in the code: a reference mkdocs-autorefs links where the site documents that object
     and prints as plain code where it does not (an *optional* reference);
   - a target outside the project (``numpy.cross``, ``scipy.optimize.milp``): plain code;
   - not found: a *required* reference to the name as written, which mkdocs-autorefs cannot
     resolve, so ``mkdocs build --strict`` fails with the docstring's file and line. The build
     checks the docstrings the site renders this way; ``tests/test_docs.py`` checks every
     docstring of the project (:attr:`DmshDocstrings.unresolved`).

   A reST ``::`` before an indented block (a drawing, a literal) becomes ``:``; the block stays a
   code block in Markdown. Double back-quotes (````x````) are already Markdown code.
"""

from __future__ import annotations

import ast
import builtins
import html
import importlib.util
import re
from collections.abc import Iterator

import griffe

#: the packages of this repository: targets under them are checked
PROJECT = ("dmsh_cad", "occ_bridge", "agents")

_ROLE = re.compile(
    r":(?:py:)?(?P<role>func|class|meth|mod|data|attr|exc|obj|const|type):`(?P<text>[^`]+)`"
)
_EXPLICIT = re.compile(r"^(?P<title>.*?)\s*<(?P<target>[^<>]+)>$")
_LITERAL = re.compile(r"(?m)(\S)::(\n[ \t]*\n[ \t]+\S)")


def _walk(obj: griffe.Object) -> Iterator[griffe.Object]:
    yield obj
    for member in list(obj.members.values()):
        if not member.is_alias:
            yield from _walk(member)


def _exists(path: str, collection: griffe.ModulesCollection) -> bool:
    try:
        collection.get_member(path)
    except Exception:  # KeyError, or an alias whose target is not loaded
        return False
    return True


def _external(name: str) -> bool:
    """Whether ``name`` is a builtin or a module outside the project that can be imported."""
    if hasattr(builtins, name):
        return True
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _resolve(obj: griffe.Object, name: str, collection: griffe.ModulesCollection) -> str | None:
    """The full path ``name`` means in the docstring of ``obj``, or None where it means
    nothing. A path outside the project is returned unchecked."""
    first, _, rest = name.partition(".")
    try:
        path = obj.resolve(first)
    except griffe.NameResolutionError:
        if first in PROJECT:
            path = first
        elif _external(first):
            return name
        else:
            return None
    full = f"{path}.{rest}" if rest else path
    if full.split(".", 1)[0] not in PROJECT:
        return full
    if _exists(full, collection):
        return full
    return None


def _where(obj: griffe.Object) -> str:
    """The file of ``obj``, relative to the working folder where it is under it."""
    try:
        return str(obj.relative_filepath)
    except ValueError:
        return str(obj.filepath)


def _code(text: str) -> str:
    return f"<code>{html.escape(text)}</code>"


def _rewrite(
    obj: griffe.Object,
    text: str,
    collection: griffe.ModulesCollection,
    unresolved: list[tuple[str, int, str]],
) -> str:
    """``text`` (the docstring of ``obj``) with its roles as references; each target that
    resolves to nothing is appended to ``unresolved`` as ``(file, line, target)``."""
    lineno = obj.docstring.lineno if obj.docstring is not None else obj.lineno

    def replace(match: re.Match) -> str:
        role, raw = match["role"], match["text"].strip()
        if explicit := _EXPLICIT.match(raw):
            title, target = explicit["title"], explicit["target"].strip()
        else:
            title, target = None, raw
        short = target.startswith("~")
        target = target.lstrip("~.!")
        if title is None:
            title = target.rsplit(".", 1)[-1] if short else target
        full = _resolve(obj, target, collection)
        if full is None:
            # a required reference autorefs will not find: the build's warning names it
            unresolved.append((_where(obj), lineno or 0, target))
            context = (
                f'domain="py" role="{role}" origin="{html.escape(obj.path)}" '
                f'filepath="{html.escape(str(obj.filepath))}" lineno="{lineno or 0}"'
            )
            return f'<autoref identifier="{html.escape(target)}" {context}>{_code(title)}</autoref>'
        if full.split(".", 1)[0] not in PROJECT:
            return _code(title)
        return f'<autoref identifier="{html.escape(full)}" optional>{_code(title)}</autoref>'

    return _LITERAL.sub(r"\1:\2", _ROLE.sub(replace, text))


def _add_lazy_exports(pkg: griffe.Module) -> None:
    lazy = pkg.members.get("_LAZY")
    if lazy is None or lazy.is_alias or getattr(lazy, "value", None) is None:
        return
    try:
        mapping = ast.literal_eval(str(lazy.value))
    except (ValueError, SyntaxError):
        return
    for name, module in mapping.items():
        if name not in pkg.members:
            pkg.set_member(name, griffe.Alias(name, f"{pkg.path}.{module}.{name}", parent=pkg))


class DmshDocstrings(griffe.Extension):
    """Lazy exports as aliases, Sphinx roles as cross-references (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__()
        self._loading = False
        #: ``(file, line, target)`` of every role, in any docstring of the project, whose
        #: target resolves to nothing (``tests/test_docs.py`` requires none)
        self.unresolved: list[tuple[str, int, str]] = []

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs) -> None:
        if pkg.name not in PROJECT:
            return
        _add_lazy_exports(pkg)
        if self._loading:  # loaded below, for another package of the project: rewritten there
            return
        # every package of the project loaded first, so that roles across packages resolve
        self._loading = True
        try:
            for name in PROJECT:
                if name not in loader.modules_collection:
                    loader.load(name)
        finally:
            self._loading = False
        for name in PROJECT:
            for obj in _walk(loader.modules_collection[name]):
                if obj.docstring is not None and obj.docstring.value:
                    obj.docstring.value = _rewrite(
                        obj, obj.docstring.value, loader.modules_collection, self.unresolved
                    )
