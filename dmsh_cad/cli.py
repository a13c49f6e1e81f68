"""Command line: ``python -m dmsh_cad mesh IN -o OUT``.

Every :class:`DmshError` (bad input, unmeshable region) ends the program with exit code 2 and a
single line on stderr; nothing half-written is left on disk.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from .errors import DmshError, GeometryError


def _load(path: Path, size: float | None, method: str):
    from .io import read_domain
    from .planar import mesh_polygon

    suffix = path.suffix.lower()
    if not path.exists():
        raise GeometryError(f"no such file: {path}")
    if suffix == ".json":
        outer, holes = read_domain(path)
        return mesh_polygon(outer, holes, size=size, method=method)
    raise GeometryError(f"unsupported input {path.name!r}: expected a .json 2D domain")


def _summary(mesh, seconds: float) -> str:
    q = mesh.quality()
    methods = sorted({b["method"] for b in mesh.info.get("blocks", [])})
    return (
        f"nodes {len(mesh.points)}  quads {q['quads']}  "
        f"scaled Jacobian min {q['min']:.3f} mean {q['mean']:.3f}  "
        f"below 0.3: {100 * q['below_0.3']:.1f}%  methods {','.join(methods)}  "
        f"time {seconds:.2f}s"
    )


def _cmd_mesh(args) -> int:
    t0 = time.perf_counter()
    mesh = _load(Path(args.input), args.size, args.method)
    mesh.validate()
    seconds = time.perf_counter() - t0
    if args.output:
        mesh.write(args.output)
    print(_summary(mesh, seconds))
    if args.report:
        rep = {"quality": mesh.quality(), "info": mesh.info, "seconds": seconds}
        target = Path(args.report)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent or ".")
        with os.fdopen(fd, "w") as fh:
            json.dump(rep, fh, indent=2, default=float)
        os.replace(tmp, target)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dmsh_cad", description="All-quad meshes of CAD models.")
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("mesh", help="mesh a 2D domain (.json)")
    m.add_argument("input")
    m.add_argument("-o", "--output", help="mesh file; the suffix picks the format")
    m.add_argument("--size", type=float, default=None, help="target edge length")
    m.add_argument(
        "--method", default="auto", choices=["auto", "agent", "expert", "fallback"]
    )
    m.add_argument("--report", help="write a JSON quality report here")
    m.set_defaults(func=_cmd_mesh)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except DmshError as exc:
        print(f"dmsh_cad: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
