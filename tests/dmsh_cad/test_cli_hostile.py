"""Hostile inputs and targets for the CLI and the library's entry points (issue 11, item 5).

Each case ends in exit code 2 with one line on stderr (or an ``OptionError`` / ``GeometryError``
from the library), is refused before any meshing where it can be, and leaves no file behind:
no temporary file, nothing half-written, nothing the user had before overwritten.
The CLI runs in-process (``cli.main``), so an escaping exception fails the test as a traceback.
"""

from __future__ import annotations

import errno
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

import dmsh_cad
from dmsh_cad import cli
from dmsh_cad.errors import GeometryError, OptionError

ROOT = Path(__file__).resolve().parents[2]
CUBE = ROOT / "samples" / "step" / "cube.step"
AS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


@pytest.fixture
def square(tmp_path) -> Path:
    """A unit square as a 2D domain: meshes in milliseconds."""
    p = tmp_path / "square.json"
    p.write_text(json.dumps([[0, 0], [1, 0], [1, 1], [0, 1]]))
    return p


@pytest.fixture
def no_meshing(monkeypatch):
    """Fail the test if meshing starts (a 2D domain meshed, a STEP file loaded): proves a
    refusal came first."""

    def meshed(*a, **k):
        raise AssertionError("meshing started before the arguments were checked")

    import dmsh_cad.planar
    import dmsh_cad.surface

    monkeypatch.setattr(dmsh_cad.planar, "mesh_polygon", meshed)
    monkeypatch.setattr(dmsh_cad.surface, "_load_and_mesh", meshed)


def refused(capsys, *argv: str, says: str = "") -> str:
    """Run the CLI; assert exit code 2 and one line on stderr (containing ``says``); the line."""
    rc = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, err
    assert lines[0].startswith("dmsh_cad: error: "), err
    assert says in lines[0], err
    return lines[0]


def files(folder: Path) -> list[str]:
    """Every file and folder under ``folder``, hidden ones (temporary files) included."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# ------------------------------------------------------------------ inputs


def test_a_folder_given_as_input_is_called_a_folder(tmp_path, capsys, no_meshing):
    folder = tmp_path / "part.step"
    folder.mkdir()
    for cmd in ("mesh", "info", "view"):
        line = refused(capsys, cmd, folder, says="is a folder")
        assert "no such file" not in line
    with pytest.raises(GeometryError, match="is a folder"):
        dmsh_cad.mesh_step(folder)


def test_missing_input_and_fifo_input(tmp_path, capsys, no_meshing):
    refused(capsys, "mesh", tmp_path / "none.step", says="no such file")
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)  # reading it would block for ever: refused without opening it
    refused(capsys, "mesh", fifo, says="not a regular file")


@pytest.mark.skipif(AS_ROOT, reason="root reads a file of mode 000")
def test_unreadable_input_by_mode(tmp_path, capsys, no_meshing):
    for name in ("part.step", "square.json"):
        p = tmp_path / name
        p.write_text("ISO-10303-21;")
        p.chmod(0)
        refused(capsys, "mesh", p, says="Permission denied")
        refused(capsys, "info", p, says="Permission denied")


@pytest.mark.skipif(not Path("/proc/self/mem").is_file(), reason="needs Linux /proc")
def test_unreadable_input_even_for_root(tmp_path, capsys, no_meshing):
    # a regular file whose read fails (EIO) whoever reads it
    for name in ("part.step", "domain.json", "mesh.vtu"):
        link = tmp_path / name
        link.symlink_to("/proc/self/mem")
        refused(capsys, "mesh", link, "-o", tmp_path / "m.vtu", says="cannot read")
        refused(capsys, "view", link, "--screenshot", tmp_path / "x.png", says="cannot read")
    assert not (tmp_path / "m.vtu").exists() and not (tmp_path / "x.png").exists()


def test_unsupported_input_suffix(tmp_path, capsys, no_meshing):
    p = tmp_path / "part.iges"
    p.write_text("x")
    refused(capsys, "mesh", p, says="unsupported input")


# ------------------------------------------------------------------ targets


def test_output_suffix_is_checked_before_meshing(square, tmp_path, capsys, no_meshing):
    for name in ("out.stl", "out.xyz", "out"):
        refused(capsys, "mesh", square, "-o", tmp_path / name, says="supported are")
    assert files(tmp_path) == ["square.json"]


def test_output_that_is_a_folder(square, tmp_path, capsys, no_meshing):
    (tmp_path / "out.vtu").mkdir()
    refused(capsys, "mesh", square, "-o", tmp_path / "out.vtu", says="is a folder")
    refused(capsys, "mesh", square, "--report", tmp_path / "out.vtu", says="is a folder")
    assert files(tmp_path) == ["out.vtu", "square.json"]


def test_output_under_a_regular_file(square, tmp_path, capsys, no_meshing):
    (tmp_path / "file").write_text("mine")
    for target in ("file/child.msh", "file/sub/child.msh"):
        refused(capsys, "mesh", square, "-o", tmp_path / target, says="not a folder")
        refused(capsys, "mesh", square, "--report", tmp_path / target.replace(".msh", ".json"), says="not a folder")
    refused(capsys, "view", square, "--screenshot", tmp_path / "file" / "x.png", says="not a folder")
    assert files(tmp_path) == ["file", "square.json"]
    assert (tmp_path / "file").read_text() == "mine"


@pytest.mark.skipif(AS_ROOT, reason="root writes into a folder of mode 555")
def test_output_into_a_read_only_folder(square, tmp_path, capsys, no_meshing):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        refused(capsys, "mesh", square, "-o", ro / "m.vtu", says="Permission denied")
        refused(capsys, "mesh", square, "--report", ro / "sub" / "r.json", says="Permission denied")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


@pytest.mark.skipif(not sys.platform.startswith("linux") or not Path("/sys/kernel").is_dir(), reason="needs Linux sysfs")
def test_output_into_a_folder_that_takes_no_file_even_for_root(square, capsys, no_meshing):
    # sysfs takes no new regular file, whoever asks
    refused(capsys, "mesh", square, "-o", "/sys/kernel/dmsh_cad_test.vtu", says="cannot write into")
    refused(capsys, "mesh", square, "--report", "/sys/kernel/dmsh_cad_test.json", says="cannot write into")
    assert not Path("/sys/kernel/dmsh_cad_test.vtu").exists()


def test_report_may_not_overwrite_the_input_or_the_mesh(square, tmp_path, capsys, no_meshing):
    refused(capsys, "mesh", square, "--report", square, says="overwrite the input")
    out = tmp_path / "m.vtu"
    refused(capsys, "mesh", square, "-o", out, "--report", out, says="overwrite the mesh")
    assert json.loads(square.read_text()) == [[0, 0], [1, 0], [1, 1], [0, 1]]


def test_outputs_into_missing_folders_are_made(square, tmp_path, capsys):
    out, rep = tmp_path / "a" / "b" / "m.vtu", tmp_path / "c" / "r.json"
    assert cli.main(["mesh", str(square), "--size", "0.25", "-o", str(out), "--report", str(rep)]) == 0
    assert "quads" in capsys.readouterr().out
    assert dmsh_cad.read(out).quality()["quads"] == json.loads(rep.read_text())["quality"]["quads"] > 0
    assert files(tmp_path) == ["a", "a/b", "a/b/m.vtu", "c", "c/r.json", "c/r.png", "square.json"]


def test_a_failed_mesh_makes_no_folder_and_no_file(tmp_path, capsys):
    odd = tmp_path / "odd.json"
    odd.write_text(json.dumps([[0, 0], [1, 0], [1, 1]]))
    refused(capsys, "mesh", odd, "-o", tmp_path / "a" / "m.vtu", "--report", tmp_path / "b" / "r.json", says="odd")
    assert files(tmp_path) == ["odd.json"]


def test_a_failed_mesh_write_keeps_what_was_there(square, tmp_path, capsys, monkeypatch):
    import dmsh_cad.io

    out, rep = tmp_path / "m.vtu", tmp_path / "r.json"
    out.write_text("old mesh")
    rep.write_text("old report")

    def full_disk(mesh, path, **kw):
        Path(path).write_text("half a mesh")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(dmsh_cad.io, "write", full_disk)
    refused(capsys, "mesh", square, "-o", out, "--report", rep, says="No space left on device")
    assert out.read_text() == "old mesh" and rep.read_text() == "old report"
    assert files(tmp_path) == ["m.vtu", "r.json", "square.json"]


def test_report_that_cannot_be_put_in_place_after_the_mesh(square, tmp_path, capsys, monkeypatch):
    # the last step that can fail: the mesh is in place (complete), the report's rename fails
    out, rep = tmp_path / "m.vtu", tmp_path / "r.json"
    rep.write_text("old report")
    replace = os.replace

    def refuse_report(src, dst):
        if Path(dst) == rep:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(dst))
        replace(src, dst)

    monkeypatch.setattr(cli.os, "replace", refuse_report)
    line = refused(capsys, "mesh", square, "-o", out, "--report", rep, says="but not the report")
    assert str(out) in line and "Permission denied" in line
    assert dmsh_cad.read(out).quality()["quads"] > 0  # the new mesh, whole
    assert rep.read_text() == "old report"  # left as it was: nothing the user had is removed
    assert files(tmp_path) == ["m.vtu", "r.json", "square.json"]  # no temporary file


def test_interrupt_during_the_write_leaves_no_temporary_file(square, tmp_path, monkeypatch):
    import dmsh_cad.io

    def interrupted(mesh, path, **kw):
        Path(path).write_text("part")
        raise KeyboardInterrupt

    monkeypatch.setattr(dmsh_cad.io, "write", interrupted)
    # the CLI turns the interrupt into exit code 130 (one line), after its clean-up
    assert cli.main(["mesh", str(square), "-o", str(tmp_path / "new" / "m.vtu"), "--report", str(tmp_path / "r.json")]) == 130
    assert files(tmp_path) == ["square.json"]


# ------------------------------------------------------------------ options


def test_bad_workers_and_size_on_the_command_line(square, capsys, no_meshing):
    for w in ("0", "-3"):
        refused(capsys, "mesh", square, "--workers", w, says="--workers")
        refused(capsys, "mesh", CUBE, "--workers", w, says="--workers")
    for bad in (("--size", "abc"), ("--workers", "1.5")):
        with pytest.raises(SystemExit) as exc:  # argparse's own refusal: usage and one error line
            cli.main(["mesh", str(square), *bad])
        assert exc.value.code == 2
        assert "invalid" in capsys.readouterr().err


@pytest.mark.parametrize("workers", [0, -1, 1.5, 2.0, "2", True, np.float64(1)])
def test_library_refuses_bad_workers_before_loading(workers, tmp_path):
    # the path does not exist: an OptionError (not "no such file") shows the check came first
    with pytest.raises(OptionError, match="workers"):
        dmsh_cad.mesh_step(tmp_path / "none.step", workers=workers)
    with pytest.raises(OptionError, match="workers"):
        dmsh_cad.mesh_shape(object(), workers=workers)


@pytest.mark.parametrize("size", [0, -1.0, math.nan, math.inf, "2", True, [1.0], 1j])
def test_library_refuses_bad_size_before_loading(size, tmp_path):
    with pytest.raises(OptionError, match="size"):
        dmsh_cad.mesh_step(tmp_path / "none.step", size=size)
    with pytest.raises(OptionError, match="size"):
        dmsh_cad.mesh_shape(object(), size=size)


def test_library_accepts_numpy_numbers_and_refuses_a_non_path():
    with pytest.raises(GeometryError, match="no such file"):  # got past the option checks
        dmsh_cad.mesh_step("none.step", size=np.float32(2), workers=np.int64(1))
    with pytest.raises(OptionError, match="path"):
        dmsh_cad.mesh_step(123)


def test_os_errors_read_as_one_line():
    e = PermissionError(errno.EACCES, os.strerror(errno.EACCES), "/a/b.msh")
    assert cli._one_line(e) == "Permission denied: /a/b.msh"
    assert cli._one_line(OSError(errno.EXDEV, "Invalid cross-device link", "a", None, "b")) == "Invalid cross-device link: a -> b"
    assert cli._one_line(GeometryError("face 3:\n  loop\n  self-intersects")) == "face 3: loop self-intersects"
