"""Dump the planar blocks of a STEP model's faces as 2D domains.

    python -m agents.dump_blocks MODEL.step -o OUT.npz [--size S] [--holed-only]

Each face the decompose stage may cut (one whole block in scaled UV or a band frame, no pole,
seam or virtual node on it: :func:`dmsh_cad.layout.layout_block`) becomes one
:class:`agents.hole.domains.HoledDomain`, its boundary nodes in that planar frame. The blocks
are the frames stage's own (:func:`dmsh_cad.surface.plan_faces`), on the sizing stage's
sampling with parity fixed (:func:`dmsh_cad.surface.segment_counts`: every face's total even,
the sampling ``decompose="none"`` meshes; the decompose stage itself reads the same frames on
the size field's counts before parity, which differ by a segment on a few edges). A domain's
``size`` is the element length the pipeline measures the cut rules in for that block (half
the global size plus half the block's median spacing, as :func:`dmsh_cad.layout.decompose_block`
has it), its ``corner`` the nodes that are CAD vertices. Load the file with
:func:`agents.hole.domains.load_domains`; ``HoleEnv(domains=...)`` draws from such a list.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from agents.hole.domains import HoledDomain, load_domains, save_domains

__all__ = ["model_blocks", "dump_blocks", "load_domains", "main"]


def model_blocks(model, size: float, name: str = "model", holed_only: bool = False):
    """The cuttable faces of an extracted model as domains, and the faces left out.

    Args:
        model: an ``occ_bridge.BRepModel``.
        size: the global element size.
        name: prefix of each domain's name (``"<name>:face<k>"``).
        holed_only: keep only the faces with holes.

    Returns:
        ``(domains, left_out)``: the domains in face order, and face -> why it was left out
        (a frame the decompose stage does not cut, or the frames stage's error).
    """
    from dmsh_cad.layout import layout_block, spacing_at
    from dmsh_cad.sampling import sample_edges
    from dmsh_cad.surface import FaceErrors, plan_faces, segment_counts

    counts, spacing = segment_counts(model, size)
    sampling = sample_edges(model, counts, spacing)
    errors = FaceErrors("skip")
    plans, _xyz = plan_faces(model, sampling, size, errors=errors)
    domains, left_out = [], dict(errors.skipped)
    for f, plan in enumerate(plans):
        if f in left_out:
            continue
        block, cuttable = layout_block(model, plan)
        if block is None or not cuttable:
            left_out[f] = "not one whole block in a frame the decompose stage cuts"
            continue
        if holed_only and len(block.loops) < 2:
            continue
        rule_h = 0.5 * (size + float(np.median(spacing_at(block))))
        corner = np.array([j == 0 or j == counts[e] for e, j in block.keys], dtype=bool)
        domains.append(
            HoledDomain(block.points, block.loops, rule_h, f"{name}:face{block.face}", corner)
        )
    return domains, left_out


def dump_blocks(path, size: float | None = None, holed_only: bool = False):
    """:func:`model_blocks` of a STEP file (``size`` default: the pipeline's, 1/25 of the
    bounding-box diagonal): ``(domains, left_out, size)``."""
    import occ_bridge as ob
    from dmsh_cad.sizing import default_size

    model = ob.extract_model(ob.load_step(path))
    size = default_size(model) if size is None else float(size)
    domains, left_out = model_blocks(model, size, Path(path).stem, holed_only)
    return domains, left_out, size


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m agents.dump_blocks", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("model", type=Path, help="a STEP file")
    parser.add_argument("-o", "--output", type=Path, required=True, help="the .npz to write")
    parser.add_argument("--size", type=float, default=None, help="global element size")
    parser.add_argument("--holed-only", action="store_true", help="only faces with holes")
    args = parser.parse_args(argv)
    from dmsh_cad.errors import DmshError

    try:
        domains, left_out, size = dump_blocks(args.model, args.size, args.holed_only)
    except DmshError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    save_domains(
        args.output,
        domains,
        source=str(args.model),
        size=repr(size),
        left_out="; ".join(f"face {f}: {why}" for f, why in sorted(left_out.items())),
    )
    holed = sum(d.n_holes > 0 for d in domains)
    print(
        f"{args.output}: {len(domains)} blocks ({holed} with holes, "
        f"{sum(d.n_holes for d in domains)} holes) at size {size:.4g}; {len(left_out)} faces left out"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
