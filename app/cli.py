"""``seampath`` entry point: one subcommand per job.

Exit codes: 0 done; 2 bad input or usage (one line on stderr naming the file or field);
3 a valid "nothing found" outcome (``{"error": ...}`` on stdout).

Each subcommand lives in ``app/commands/<name>.py`` with ``add_arguments(parser)`` and
``run(args) -> int``. Those modules import only the standard library at the top, so
``seampath path`` does not pay for importing torch.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence

from app.errors import InputError, NothingFoundError

# name -> (module, one-line help). One explicit table: no registration by import side effect.
COMMANDS: dict[str, tuple[str, str]] = {
    "synth": ("app.commands.synth", "make synthetic data sets (fixed, wrist, bead)"),
    "locate": ("app.commands.locate", "find the window corner in a fixed-camera image"),
    "detect": ("app.commands.detect", "segment seams in wrist-camera images"),
    "path": ("app.commands.path", "centerline of a seam mask"),
    "train": ("app.commands.train", "train the seam segmenter"),
    "evaluate": ("app.commands.evaluate", "COCO mAP and mask IoU of a seam model"),
    "run": ("app.commands.run", "run the cleaning cycle on a station"),
    "bead": ("app.commands.bead", "3D weld-bead segmentation and grinding plans"),
    "calibrate": ("app.commands.calibrate", "camera intrinsics, fixed camera, hand-eye"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, as for any bad input
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="seampath", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (module_name, help_text) in COMMANDS.items():
        module = importlib.import_module(module_name)
        cmd = sub.add_parser(
            name,
            help=help_text,
            description=module.__doc__,
            formatter_class=argparse.RawDescriptionHelpFormatter,  # keep the usage examples
        )
        module.add_arguments(cmd)
        cmd.set_defaults(_module=module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._module.run(args) or 0)
    except InputError as exc:
        print(f"seampath {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except NothingFoundError as exc:
        print(json.dumps({"error": str(exc)}))
        return 3
    except KeyboardInterrupt:
        print(f"seampath {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
