"""The benchmarks' CSV output: written beside its target and renamed into place when complete, so
that a run cut short leaves no half-written table."""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path


def write_rows(path: str | os.PathLike, rows: Sequence[dict], fieldnames: Sequence[str] | None = None) -> None:
    """``rows`` (dicts) as a CSV table at ``path``; the columns are ``fieldnames``, else the first
    row's keys."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(fieldnames or rows[0]))
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)
