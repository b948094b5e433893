"""The ``pfmocap`` command."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from pfmocap import __version__
from pfmocap.errors import PfmocapError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``pfmocap`` command and its sub-commands."""
    parser = argparse.ArgumentParser(
        prog="pfmocap",
        description="Markerless human motion capture with particle filters.",
    )
    parser.add_argument("--version", action="version", version=f"pfmocap {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_synth(commands)
    return parser


def _add_synth(commands) -> None:
    from pfmocap.geometry.rigs import RIG_LAYOUTS
    from pfmocap.synth.noise import PRESETS

    synth = commands.add_parser(
        "synth", help="render a BVH clip on a body through a camera rig into a session",
        description="Render real motion capture (a BVH clip) on the data-driven body through "
                    "a camera rig into a session folder with exact ground truth (truth.npz).")
    synth.add_argument("clip", help="the BVH file (CMU, Bandai Namco, …)")
    synth.add_argument("--out", required=True, help="the session folder to write")
    synth.add_argument("--rig", default="humaneva4", choices=sorted(RIG_LAYOUTS),
                       help="camera layout (default humaneva4: four 656×490 colour cameras "
                            "in the corners, 2 m high)")
    synth.add_argument("--rig-radius", type=float, default=None,
                       help="cameras' distance from the centre of the motion, metres "
                            "(default: the rig's, widened for large motions)")
    synth.add_argument("--frames", default=None,
                       help="clip frames A:B to use (A to B-1, from 0, at the clip's rate; "
                            "default all)")
    synth.add_argument("--fps", type=float, default=60.0, help="session frame rate (60)")
    synth.add_argument("--noise", default="realistic", choices=list(PRESETS),
                       help="clean, realistic (the default) or hard; see the README")
    synth.add_argument("--height", type=float, default=None,
                       help="the subject's height in metres (default: the shape's own)")
    synth.add_argument("--shape-seed", type=int, default=0, help="which subject shape (0)")
    synth.add_argument("--seed", type=int, default=0, help="seed of everything else (0)")
    synth.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    synth.add_argument("--quiet", action="store_true", help="no progress bar")
    synth.set_defaults(handler=_run_synth)


def _run_synth(args) -> int:
    from pfmocap.synth.generate import parse_frames, synthesise

    path = synthesise(args.clip, args.out, rig=args.rig, frames=parse_frames(args.frames),
                      fps=args.fps, noise=args.noise, height=args.height,
                      shape_seed=args.shape_seed, seed=args.seed, rig_radius=args.rig_radius,
                      overwrite=args.overwrite, progress=not args.quiet)
    print(f"wrote {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; user errors print a one-line message and return 1."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command is None:
            parser.print_help()
            return 0
        handler = getattr(args, "handler", None)
        if handler is None:  # pragma: no cover - every sub-command sets one
            parser.error(f"unknown command {args.command!r}")
        return int(handler(args) or 0)
    except PfmocapError as error:
        print(f"pfmocap: error: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
