"""Make synthetic data sets from the scene model.

seampath synth fixed OUT --n 20 --seed 1 [--clean]   fixed-camera scenes, camera.yaml, truth.json
seampath synth wrist OUT --n 200 --seed 1            a COCO set of wrist-camera close-ups
    [--negatives 0.15] [--partly-cleaned 0.12]       (how often cleaned / half-cleaned corners)
seampath synth bead  OUT --n 20 --seed 1             weld-bead point clouds with labels
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("kind", choices=["fixed", "wrist", "bead"])
    parser.add_argument("out", help="output directory")
    parser.add_argument("--n", type=int, default=10, help="number of samples")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--clean", action="store_true", help="fixed: corners without flash")
    parser.add_argument(
        "--table",
        choices=["mixed", "plain", "cluttered"],
        default="mixed",
        help="fixed: table surfaces (mixed = alternate plain and cluttered)",
    )
    parser.add_argument(
        "--negatives",
        type=float,
        default=None,
        help="wrist: share of cleaned corners without flash (default 0.15)",
    )
    parser.add_argument(
        "--partly-cleaned",
        type=float,
        default=None,
        help="wrist: share of seams seen after an imperfect pass (default 0.12)",
    )
    parser.add_argument(
        "--same-camera",
        action="store_true",
        help="fixed: one nominal camera for every image (default: a randomised camera each)",
    )


def run(args: argparse.Namespace) -> int:
    from app.errors import InputError

    if args.n <= 0:
        raise InputError(f"--n: expected a positive count, got {args.n}")
    if args.kind == "fixed":
        from datasets.synthetic.fixed_set import write_fixed_set

        write_fixed_set(
            args.out,
            n=args.n,
            seed=args.seed,
            clean=args.clean,
            table=args.table,
            vary_camera=not args.same_camera,
        )
    elif args.kind == "wrist":
        from datasets.synthetic.wrist_set import (
            NEGATIVE_FRACTION,
            PARTLY_CLEANED_FRACTION,
            write_wrist_set,
        )

        write_wrist_set(
            args.out,
            n=args.n,
            seed=args.seed,
            negative_fraction=NEGATIVE_FRACTION if args.negatives is None else args.negatives,
            partly_cleaned_fraction=(
                PARTLY_CLEANED_FRACTION if args.partly_cleaned is None else args.partly_cleaned
            ),
        )
    else:
        from datasets.synthetic.bead_set import write_bead_set

        write_bead_set(args.out, n=args.n, seed=args.seed)
    return 0
