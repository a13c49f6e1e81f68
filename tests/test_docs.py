"""The documentation site: it builds with no warning, and it documents the whole public API.

``mkdocs build --strict`` fails on any warning: a docstring whose Sphinx role names an object
that does not exist (``docs/_ext/griffe_dmsh.py`` turns roles into cross-references), a
docstring section griffe cannot parse, a broken link or anchor between pages. The tests skip
where the ``docs`` extra is not installed (``pip install -e ".[docs]"``).
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import dmsh_cad

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

_DOCS_EXTRA = ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python", "griffe")
_missing = [m for m in _DOCS_EXTRA if importlib.util.find_spec(m.split(".")[0]) is None]
needs_docs = pytest.mark.skipif(
    bool(_missing),
    reason=f'the docs extra is not installed ({", ".join(_missing)} missing): pip install -e ".[docs]"',
)


def _directives(page: Path) -> set[str]:
    """The identifiers of the page's mkdocstrings blocks (``::: dmsh_cad.mesh_step``)."""
    return set(re.findall(r"^::: *([\w.]+) *$", page.read_text(), flags=re.MULTILINE))


def test_every_public_name_is_on_the_api_page():
    # a name added to dmsh_cad.__all__ without a block on the API page fails here
    documented = {ident.rsplit(".", 1)[-1] for ident in _directives(DOCS / "api.md")}
    missing = sorted(set(dmsh_cad.__all__) - documented)
    assert not missing, f"docs/api.md has no ::: block for dmsh_cad.{', dmsh_cad.'.join(missing)}"


def test_every_page_is_in_the_nav():
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = sorted(
        p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md") if "_ext" not in p.parts
    )
    assert pages, "no pages under docs/"
    assert [p for p in pages if p not in nav] == []


@needs_docs
def test_every_sphinx_role_in_the_project_resolves():
    # the build checks the docstrings the site renders; this checks all of them
    import griffe

    spec = importlib.util.spec_from_file_location("griffe_dmsh", DOCS / "_ext" / "griffe_dmsh.py")
    ext_module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ext_module)
    ext = ext_module.DmshDocstrings()
    loader = griffe.GriffeLoader(
        search_paths=[str(ROOT)], docstring_parser="google", extensions=griffe.load_extensions(ext)
    )
    loader.load("dmsh_cad")
    for name in ext_module.PROJECT:
        assert name in loader.modules_collection
    assert ext.unresolved == [], "roles naming nothing: " + "; ".join(
        f"{file}:{line} {target}" for file, line, target in ext.unresolved
    )


@needs_docs
def test_site_builds_strict(tmp_path):
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")  # Material's banner about MkDocs 2.0
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "--config-file",
            str(ROOT / "mkdocs.yml"),
            "--site-dir",
            str(site),
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    log = run.stdout + run.stderr
    assert run.returncode == 0, log
    assert "WARNING" not in log, log
    # the blocks rendered, under the public names
    api = (site / "api" / "index.html").read_text()
    for name in dmsh_cad.__all__:
        assert f'id="dmsh_cad.{name}"' in api, f"dmsh_cad.{name} is not rendered on the API page"
    import occ_bridge

    occ = (site / "occ_bridge" / "index.html").read_text()
    for name in occ_bridge.__all__:
        assert f'id="occ_bridge.{name}"' in occ, f"occ_bridge.{name} is not rendered on its page"
    # the command line's help was put in by the hook
    cli = (site / "cli" / "index.html").read_text()
    assert "cli-help" not in cli and "usage: dmsh_cad mesh" in cli
