"""`railgrip inspect BAG [--json] [--plot PNG]`: what a bag holds and what happened in it.

Topics with types and counts, duration, the adhesion thresholds (the paper's M0 and the quasi-static one, from
the recorded parameters), per axle the onset of frictional slip (time, applied torque, force), the vibration
intervals with their dominant frequency and the slip events, the recorded vehicle as a table and the `railgrip`
provenance record (`railgrip_core.analysis.report`); `--plot` writes the figure of `railgrip_core.analysis.plot`.  A single-axle
bag is the vehicle with N = 1.  A bag cut by a killed recorder is read up to its last complete chunk and said
so.  Needs no ROS: it works with the core install alone.
"""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import BagError, RailgripError
from .report import report, text
from ..sweep.summary import inspect_sweep, is_sweep_dir

__all__ = ["main", "report", "text"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="railgrip inspect", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bag", help="bag file (.mcap), a rosbag2 directory holding one, or a sweep directory")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="PNG", help="write the Figs. 6-8 style plot")
    args = parser.parse_args(argv)
    if is_sweep_dir(args.bag):  # the output directory of `railgrip sweep`
        return inspect_sweep(args.bag, args.json)
    try:
        rep = report(args.bag)
        if args.plot:
            from .plot import plot_bag
            plot_bag(args.bag, args.plot)
    except (BagError, RailgripError) as err:
        print(f"railgrip inspect: {err}", file=sys.stderr)
        return 2
    except ImportError as err:
        print(f"railgrip inspect: --plot needs matplotlib ({err})", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rep, indent=2, default=str, allow_nan=True))
    else:
        print("\n".join(text(rep)))
        if args.plot:
            print(f"plot: {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
