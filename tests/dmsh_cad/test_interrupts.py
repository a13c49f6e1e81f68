"""Interrupts and killed parents (issue 11, item 4).

A real part is meshed by the CLI (or by ``mesh_step``) in a subprocess with two pool workers;
once both workers exist, the parent gets a signal. A killed parent leaves no worker behind
after 5 s; SIGINT ends the CLI within about a second (asserted: 3 s) with exit code 130 and one
line on stderr, SIGTERM with 143 and one line; the library raises ``KeyboardInterrupt`` with its
workers already gone; nothing is left in the output folder, not even a temporary file.
Children are found through ``/proc`` (Linux).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

pytest.importorskip("cadquery")

pytestmark = [
    pytest.mark.occ,
    pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc"),
]

ROOT = Path(__file__).resolve().parents[2]
#: about 10 s to mesh alone (longer on a busy machine), most of it in the pool
PART = ROOT / "samples" / "step" / "trimesh_base_interface.step"
CUBE = ROOT / "samples" / "step" / "cube.step"
WORKERS = 2


def _stat(pid: int) -> list[str] | None:
    """Fields of ``/proc/<pid>/stat`` after the command name (state first), or None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2 :].split()


def children(pid: int) -> list[int]:
    """Pids of the live children of ``pid``."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (st := _stat(int(entry))) and st[1] == str(pid) and st[0] != "Z":
            out.append(int(entry))
    return out


def alive(pid: int) -> bool:
    st = _stat(pid)
    return st is not None and st[0] not in ("Z", "X")


def start(argv: list[str], folder: Path) -> subprocess.Popen:
    """Run ``python argv...`` with stdout and stderr in files of ``folder`` (not pipes: a
    worker left alive would hold a pipe open)."""
    return subprocess.Popen(
        [sys.executable, *argv],
        stdout=open(folder / "stdout", "w"),
        stderr=open(folder / "stderr", "w"),
        cwd=folder,
    )


def start_cli(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    out = tmp_path / "out"
    out.mkdir()
    p = start(["-m", "dmsh_cad", "mesh", str(PART), "-o", str(out / "m.msh"), "--workers", str(WORKERS)], tmp_path)
    return p, out


def wait_for_workers(p: subprocess.Popen, n: int = WORKERS, timeout: float = 60) -> list[int]:
    """The pids of ``p``'s ``n`` pool workers, once they all exist."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert p.poll() is None, "the run ended before its workers started"
        if len(kids := children(p.pid)) >= n:
            time.sleep(0.5)  # into the chunks
            assert p.poll() is None, "the run ended before it could be interrupted"
            return kids
        time.sleep(0.05)
    p.kill()
    raise AssertionError(f"no {n} workers after {timeout} s")


def assert_gone(pids: list[int], within: float = 5.0) -> None:
    deadline = time.monotonic() + within
    while (left := [k for k in pids if alive(k)]) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not left, f"workers {left} still alive {within} s after their parent"


@pytest.fixture
def workers_reaped():
    """A list to put worker pids in; whatever of them is still alive after the test is killed
    (a failed test must not leave its workers to the next)."""
    pids: list[int] = []
    yield pids
    for k in pids:
        if alive(k):
            os.kill(k, signal.SIGKILL)


def stopped(p: subprocess.Popen, sig: int) -> tuple[int, float]:
    """Send ``sig`` to ``p``; its exit code and the seconds it took to exit."""
    t = time.monotonic()
    p.send_signal(sig)
    try:
        rc = p.wait(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        raise AssertionError(f"still running 30 s after signal {sig}") from None
    return rc, time.monotonic() - t


def finish(p: subprocess.Popen, timeout: float) -> subprocess.Popen:
    """``p`` once it has ended (killed if it is still running after ``timeout`` seconds)."""
    try:
        p.wait(timeout=timeout)
    finally:
        if p.poll() is None:
            p.kill()
    return p


def stderr_lines(tmp_path: Path) -> list[str]:
    return (tmp_path / "stderr").read_text().strip().splitlines()


def test_a_killed_parent_leaves_no_worker(tmp_path, workers_reaped):
    p, out = start_cli(tmp_path)
    workers = wait_for_workers(p)
    workers_reaped += workers
    rc, _ = stopped(p, signal.SIGKILL)
    assert rc == -signal.SIGKILL
    assert_gone(workers)


@pytest.mark.parametrize(
    ("sig", "code", "line"),
    [(signal.SIGINT, 130, "dmsh_cad: interrupted"), (signal.SIGTERM, 143, "dmsh_cad: terminated")],
)
def test_cli_stops_within_seconds_on_sigint_and_sigterm(tmp_path, workers_reaped, sig, code, line):
    p, out = start_cli(tmp_path)
    workers = wait_for_workers(p)
    workers_reaped += workers
    rc, seconds = stopped(p, sig)
    assert rc == code, (tmp_path / "stderr").read_text()
    assert seconds < 3.0, f"{seconds:.1f} s to stop"
    assert stderr_lines(tmp_path) == [line]  # one line, no traceback
    assert_gone(workers, within=0.5)  # stopped by the parent, not by their watch on it
    assert os.listdir(out) == []


def test_mesh_step_raises_keyboardinterrupt_with_its_workers_gone(tmp_path):
    """As in Jupyter: SIGINT to the process alone while ``mesh_step`` runs its pool; the
    workers are gone when the exception arrives, while the parent lives on."""
    script = textwrap.dedent(
        f"""
        import os, signal, threading, time
        import dmsh_cad

        def children(pid):
            out = []
            for e in filter(str.isdigit, os.listdir("/proc")):
                try:
                    st = open(f"/proc/{{e}}/stat").read()
                except OSError:
                    continue
                st = st[st.rindex(")") + 2 :].split()
                if st[1] == str(pid) and st[0] != "Z":
                    out.append(int(e))
            return out

        def interrupt():
            while len(children(os.getpid())) < {WORKERS}:
                time.sleep(0.05)
            time.sleep(0.5)
            global t0
            t0 = time.monotonic()
            os.kill(os.getpid(), signal.SIGINT)

        threading.Thread(target=interrupt, daemon=True).start()
        try:
            dmsh_cad.mesh_step({str(PART)!r}, workers={WORKERS})
        except KeyboardInterrupt:
            print(time.monotonic() - t0, children(os.getpid()))
        """
    )
    p = finish(start(["-c", script], tmp_path), 120)
    out = (tmp_path / "stdout").read_text().split(maxsplit=1)
    assert p.returncode == 0 and len(out) == 2, (tmp_path / "stderr").read_text()
    assert float(out[0]) < 3.0
    assert out[1].strip() == "[]"


def test_sigterm_during_the_write_leaves_no_file(tmp_path):
    """SIGTERM arrives while the .msh is half written (the writer sends it to its own process
    after writing some lines): the run ends with 143 and one line, and neither the mesh nor
    any temporary file is left."""
    out = tmp_path / "out"
    out.mkdir()
    script = textwrap.dedent(
        f"""
        import os, signal, sys, time
        from dmsh_cad import cli, io

        own = io._WRITERS["gmsh"]

        def half_then_terminated(mesh, f, **options):
            f.write("$MeshFormat\\n4.1 0 8\\n$EndMeshFormat\\n")
            f.flush()
            print(sorted(os.listdir({str(out)!r})), flush=True)  # the temporary files
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(30)
            own.write(mesh, f, **options)

        io._WRITERS["gmsh"] = io._Writer(own.check, half_then_terminated)
        sys.exit(cli.main(["mesh", {str(CUBE)!r}, "-o", {str(out / "m.msh")!r}, "--workers", "1"]))
        """
    )
    p = finish(start(["-c", script], tmp_path), 60)
    assert p.returncode == 143, (tmp_path / "stderr").read_text()
    assert stderr_lines(tmp_path) == ["dmsh_cad: terminated"]
    assert (tmp_path / "stdout").read_text().strip() != "[]"  # it was in the middle of a write
    assert os.listdir(out) == []


def test_an_error_raised_from_an_interrupt_is_the_interrupt(tmp_path, monkeypatch, capsys):
    """An extension module interrupted in its import (OCP, at the start of a run) raises
    ``ImportError: initialization failed`` from the ``KeyboardInterrupt``: still exit 130 with
    one line, not a traceback."""
    from dmsh_cad import cli, surface

    def interrupted_import(*args, **kwargs):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(surface, "_load_and_mesh", interrupted_import)
    assert cli.main(["mesh", str(CUBE), "-o", str(tmp_path / "m.msh")]) == 130
    assert capsys.readouterr().err.strip().splitlines() == ["dmsh_cad: interrupted"]
    assert os.listdir(tmp_path) == []


def test_an_interrupt_the_error_chain_lost_is_still_the_interrupt(tmp_path, monkeypatch, capsys):
    """numpy, interrupted while its C core loads, raises ``ImportError: PyCapsule_Import could
    not import module "datetime"`` with the interrupt nowhere in its chain (CI saw it at the start
    of a run): the SIGINT that really arrived still makes it exit 130 with one line."""
    from dmsh_cad import cli, surface

    def interrupted_import(*args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except KeyboardInterrupt:
            pass
        raise ImportError('PyCapsule_Import could not import module "datetime"') from None

    monkeypatch.setattr(surface, "_load_and_mesh", interrupted_import)
    assert cli.main(["mesh", str(CUBE), "-o", str(tmp_path / "m.msh")]) == 130
    assert capsys.readouterr().err.strip().splitlines() == ["dmsh_cad: interrupted"]
    assert os.listdir(tmp_path) == []
    # and an ImportError with no interrupt behind it is still an error, not an interrupt
    monkeypatch.setattr(surface, "_load_and_mesh", lambda *a, **k: (_ for _ in ()).throw(ImportError("x")))
    with pytest.raises(ImportError):
        cli.main(["mesh", str(CUBE), "-o", str(tmp_path / "m.msh")])


@pytest.mark.parametrize("delay", [0.05, 0.1, 0.15, 0.2, 0.3, 0.6])
def test_sigint_while_the_modules_load_gives_no_traceback(tmp_path, delay):
    """An interrupt at any moment of the start (the imports take a few tenths of a second):
    exit 130 with one line once the project's code runs. Before that the interpreter's own
    start-up (site-packages' .pth files) may still be running: its traceback names none of our
    files, and is Python's, not ours."""
    p, out = start_cli(tmp_path)
    time.sleep(delay)
    rc, _ = stopped(p, signal.SIGINT)
    err = (tmp_path / "stderr").read_text()
    if "Traceback" in err:
        assert "/dmsh_cad/" not in err and "/agents/" not in err, err
    else:
        assert rc in (130, -signal.SIGINT), err
        if rc == 130:
            assert err.strip().splitlines() == ["dmsh_cad: interrupted"]
    assert os.listdir(out) == []


def test_importing_the_library_leaves_sigint_alone():
    """Only ``python -m dmsh_cad`` takes SIGINT over from its first line; a program that
    imports the package keeps Python's own handler."""
    code = "import signal, dmsh_cad; print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.stdout.strip() == "True", r.stderr


def test_the_start_handler_exits_130_with_one_line(tmp_path):
    """The handler ``python -m dmsh_cad`` installs first, called as a signal would call it."""
    code = "import sys; sys.orig_argv = [sys.executable, '-m', 'dmsh_cad']; import dmsh_cad, signal; signal.getsignal(signal.SIGINT)(2, None)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 130 and r.stderr.strip().splitlines() == ["dmsh_cad: interrupted"], r.stderr
