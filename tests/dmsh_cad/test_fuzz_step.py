"""Fuzzed STEP files (issue 11): damaged copies of a real part, each run through the CLI in its
own process. Every run ends in a valid mesh (exit 0, the file written) or in exit 2 with one
line on stderr; never a traceback, a crash, a hang, or a file left behind.

The damage is what a broken download, a bad exporter or a hostile tester gives: truncation,
entities shuffled, dropped or pointing nowhere, random or huge numbers in place of
coordinates, zero directions, flipped bytes, garbage after the header. A file with missing
entities crashes OCC's STEP reader outright (a segmentation fault in the transfer): the reader
runs in a forked child (:func:`occ_bridge.load_step`), which is what these tests hold.
"""

from __future__ import annotations

import os
import random
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

pytest.importorskip("OCP")

pytestmark = pytest.mark.occ

ROOT = Path(__file__).resolve().parents[2]
PART = ROOT / "samples" / "step" / "bracket.step"
TIMEOUT = 120.0  # the bracket meshes in about 3 s; a hang is anything near this


def _statements(text: str) -> tuple[str, list[str], str]:
    head, rest = text.split("DATA;", 1)
    data, tail = rest.rsplit("ENDSEC;", 1)
    return head + "DATA;\n", [s.strip() + ";" for s in re.split(r";\s*\n", data) if s.strip()], "ENDSEC;" + tail


def damaged(src: bytes, seed: int) -> dict[str, bytes]:
    """Damaged copies of the STEP bytes ``src``, by name; the same for the same ``seed``."""
    rng = random.Random(seed)
    text = src.decode("latin-1")
    head, st, tail = _statements(text)
    out = {f"truncated_{f}": src[: int(len(src) * f)] for f in (0.05, 0.3, 0.6, 0.95)}
    shuffled = st[:]
    rng.shuffle(shuffled)
    out["shuffled"] = (head + "\n".join(shuffled) + "\n" + tail).encode()
    out["dropped_statements"] = (head + "\n".join(s for s in st if rng.random() > 0.05) + "\n" + tail).encode()

    def coordinates(value, share):
        def sub(m):
            if rng.random() > share:
                return m.group(0)
            return "CARTESIAN_POINT('',(" + ",".join(value() for _ in range(m.group(1).count(",") + 1)) + "))"

        return re.sub(r"CARTESIAN_POINT\('[^']*',\(([^)]*)\)\)", sub, text).encode()

    out["random_coordinates"] = coordinates(lambda: f"{rng.uniform(-1e3, 1e3):.6g}", 1.0)
    out["some_random_coordinates"] = coordinates(lambda: f"{rng.uniform(-50, 50):.6g}", 0.1)
    out["huge_coordinates"] = coordinates(lambda: f"{rng.choice([1e30, -1e30, 1e300]):.3E}", 0.3)
    out["zero_directions"] = re.sub(
        r"DIRECTION\('[^']*',\([^)]*\)\)",
        lambda m: "DIRECTION('',(0.,0.,0.))" if rng.random() < 0.3 else m.group(0), text,
    ).encode()
    out["dangling_references"] = re.sub(
        r"#(\d+)(?=[,)])", lambda m: "#999999" if rng.random() < 0.05 else m.group(0), text
    ).encode()
    flipped = bytearray(src)
    start = src.index(b"DATA;")
    for _ in range(40):
        flipped[rng.randrange(start, len(src))] = rng.randrange(256)
    out["flipped_bytes"] = bytes(flipped)
    out["empty_data"] = (head + tail).encode()
    out["garbage_after_header"] = src[:start] + bytes(rng.randrange(256) for _ in range(5000))
    out["no_end"] = text.replace("END-ISO-10303-21;", "").encode()
    return out


def _run(folder: Path) -> tuple[int | None, str, list[str]]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    try:
        p = subprocess.run(
            [sys.executable, "-m", "dmsh_cad", "mesh", "in.step", "-o", "out/m.msh", "--workers", "1"],
            cwd=folder, env=env, capture_output=True, text=True, timeout=TIMEOUT,
        )
    except subprocess.TimeoutExpired:
        return None, "", []
    return p.returncode, p.stderr, sorted(os.listdir(folder / "out"))


def check_all(tmp_path: Path, cases: dict[str, bytes]) -> None:
    folders = []
    for name, data in cases.items():
        folder = tmp_path / name
        (folder / "out").mkdir(parents=True)
        (folder / "in.step").write_bytes(data)
        folders.append(folder)
    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(_run, folders))
    bad = []
    for folder, (rc, err, left) in zip(folders, results):
        lines = err.strip().splitlines()
        if rc is None:
            bad.append(f"{folder.name}: still running after {TIMEOUT:.0f} s")
        elif rc == 0:
            if left != ["m.msh"]:
                bad.append(f"{folder.name}: exit 0 but out/ holds {left}")
        elif rc != 2 or len(lines) != 1 or not lines[0].startswith("dmsh_cad: error: "):
            bad.append(f"{folder.name}: exit {rc}, stderr {err[-400:]!r}")
        elif left:
            bad.append(f"{folder.name}: refused but left {left}")
    assert not bad, "\n".join(bad)


def test_the_damage_is_real_and_seeded():
    src = PART.read_bytes()
    a, b = damaged(src, 0), damaged(src, 0)
    assert a == b and len(a) == 15
    assert all(v != src for v in a.values())


def test_damaged_step_files_end_in_a_mesh_or_one_line(tmp_path):
    check_all(tmp_path, damaged(PART.read_bytes(), seed=0))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("part", ["cube.step", "cylinder.step", "nist_ftc09_thinplate.stp"])
def test_more_damage(tmp_path, part, seed):
    check_all(tmp_path, damaged((ROOT / "samples" / "step" / part).read_bytes(), seed))
