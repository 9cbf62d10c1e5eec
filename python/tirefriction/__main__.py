"""Command line of the package: ``python -m tirefriction plot RUN.mcap -o fig.png``."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tirefriction", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser(
        "plot",
        help="the paper's Fig. 5, 7 and 10 from an MCAP recording (e.g. `tire sim --out`)",
    )
    p.add_argument("recording", help="MCAP file with /tire/W/frames channels")
    p.add_argument("-o", "--out", default="fig.png", help="output image (PNG), default fig.png")
    p.add_argument("--wheel", default=None, help="FL, FR, RL or RR (default: the first recorded)")
    p.add_argument("--model", default=None, help="model file (default: the embedded models/default.json)")
    p.add_argument("--dpi", type=int, default=120)
    args = parser.parse_args(argv)

    import tirefriction as tf
    from tirefriction.plot import plot_recording

    try:
        out = plot_recording(args.recording, args.out, wheel=args.wheel, model=args.model, dpi=args.dpi)
    except tf.TireFrictionError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
