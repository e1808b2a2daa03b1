"""`railgrip bench-control CONTROLLER [CONTROLLER ...] [--family FILE] [--param NAME=VALUE] [--out DIR]`

Runs each controller (a registered name: observer, slip_speed, reduce_on_slip; or your own `module:Class`) with
its defaults (and any --param) on every case of the benchmark family (default config/benchmarks/
antislip_family.yaml), next to open loop and the ideal controller, on Dask (a LocalCluster of --workers
processes, or --scheduler ADDR; --in-process runs them one after the other here).  Prints one table per
controller (a row per case) and the spread of every figure over the family (railgrip_core.studies.bench);
--out DIR writes DIR/rows.csv (every run), DIR/table.md and DIR/utilisation.png.  A run that takes more than
--cpu-budget seconds of CPU or --wall-budget seconds of wall clock is stopped and shown "timed out" (its figures
empty, its spread left out).  Exit 2 on a bad file or parameter.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import yaml

from ..errors import RailgripError
from .bench import (DEFAULT_CPU_BUDGET, DEFAULT_WALL_BUDGET, FIGURES, IDEAL, OPEN_LOOP, ROW_FIELDS, BenchRow,
                    bench_rows, spread, timed_out)

DEFAULT_FAMILY = Path(__file__).resolve().parents[2] / "config" / "benchmarks" / "antislip_family.yaml"
UNITS = {"utilisation": "%", "mean_utilisation": "%", "peak_slip_speed": "m/s", "rms_slip_speed": "m/s",
         "longest_stick_slip": "s", "readhesion_time": "s", "distance_lost": "m", "contact_energy": "kJ",
         "slip_events": ""}


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="railgrip bench-control", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("controllers", nargs="+", metavar="CONTROLLER", help="registered name or module:Class")
    parser.add_argument("--family", default=str(DEFAULT_FAMILY), metavar="FILE", help="benchmark family spec")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="a controller parameter for every CONTROLLER given (repeatable; YAML value)")
    parser.add_argument("--cases", metavar="WORDS", help="only the cases whose name contains one of these "
                        "comma-separated words")
    parser.add_argument("--contact", metavar="MODEL|FILE", help="run every case under this contact law: a name "
                        "without constants (lewandowski) or a YAML file with a `contact:` key (a scenario qualifies)")
    parser.add_argument("--out", metavar="DIR", help="write DIR/rows.csv, DIR/table.md and DIR/utilisation.png")
    parser.add_argument("--traces", metavar="CASE", help="with --out: also DIR/traces.png, the leading axle's traces "
                        "of the first case whose name contains CASE, per controller (run again in-process)")
    parser.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: one per core)")
    parser.add_argument("--scheduler", metavar="ADDR", help="an existing Dask scheduler, e.g. tcp://HOST:8786")
    parser.add_argument("--in-process", action="store_true", help="no Dask: run the cases one after the other")
    parser.add_argument("--cpu-budget", type=float, default=DEFAULT_CPU_BUDGET, metavar="S",
                        help=f"CPU seconds one run may take before it is shown timed out ({DEFAULT_CPU_BUDGET:g})")
    parser.add_argument("--wall-budget", type=float, default=DEFAULT_WALL_BUDGET, metavar="S",
                        help=f"wall-clock seconds one run may take ({DEFAULT_WALL_BUDGET:g})")
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    for name in ("cpu_budget", "wall_budget"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            parser.error(f"--{name.replace('_', '-')} must be a positive number of seconds, got {value!r}")
    return args


def controller_docs(names, params) -> dict[str, dict]:
    """label -> `controller:` mapping; the parameters are checked when each case builds its controller, and
    once here on a throw-away instance so a typo stops the bench before anything runs."""
    from ..control import controller_class
    extra = {}
    for item in params:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise RailgripError(f"--param takes NAME=VALUE, got {item!r}")
        extra[key.strip()] = yaml.safe_load(value)
    docs = {}
    for name in names:
        cls = controller_class(name)
        unknown = sorted(set(extra) - set(cls.PARAMETERS) - {"rate"})
        if unknown:
            raise RailgripError(f"--param {unknown[0]}: is not a parameter of `{name}` "
                                f"(known: {', '.join(['rate', *cls.PARAMETERS])})")
        docs[name] = {"type": name, **extra}
    return docs


def contact_block(value: str | None):
    """--contact: None, a law's name, or the `contact:` block of a YAML file."""
    if value is None or not value.endswith((".yaml", ".yml")):
        return value
    try:
        doc = yaml.safe_load(Path(value).read_text())
    except (OSError, yaml.YAMLError) as err:
        raise RailgripError(f"--contact {value}: cannot be read ({err})") from None
    if not isinstance(doc, dict) or doc.get("contact") is None:
        raise RailgripError(f"--contact {value}: has no `contact:` key")
    return doc["contact"]


def run(cases, docs, args) -> list[BenchRow]:
    budget = {"cpu_budget": args.cpu_budget, "wall_budget": args.wall_budget}
    if args.in_process:
        return bench_rows(cases, docs, **budget)
    from ..sweep.cluster import dask_client
    with dask_client(args.workers, args.scheduler) as client:
        return bench_rows(cases, docs, client, **budget)


def _cell(value: float, unit: str) -> str:
    if isinstance(value, float) and math.isnan(value):
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "never"
    if unit == "%":
        return f"{100 * value:.1f}"
    if unit == "kJ":
        return f"{value / 1e3:.0f}"
    return f"{value:.0f}" if unit == "" else f"{value:.2f}"


def table(rows: list[BenchRow], label: str) -> list[str]:
    """Markdown: one row per case for `label`, with open loop's utilisation beside it, then the spread."""
    ol = {r.case: r for r in rows if r.controller == OPEN_LOOP}
    mine = [r for r in rows if r.controller == label]
    head = ["case", *(f"{f} [{UNITS[f]}]" if UNITS[f] else f for f in FIGURES), "open loop util. [%]", "error"]
    out = [f"### {label}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in mine:
        figures = [_cell(getattr(r, f), UNITS[f]) for f in FIGURES]
        if timed_out(r):
            figures[0] = "timed out"
        cells = [r.case, *figures, _cell(ol[r.case].utilisation, "%") if r.case in ol else "-", r.error or ""]
        out.append("| " + " | ".join(cells) + " |")
    out += ["", f"Spread over {len(mine)} cases:", "", "| figure | median | 10 % tail | worst |", "|---|---|---|---|"]
    for f in FIGURES:
        s = spread(mine, f)
        out.append(f"| {f} [{UNITS[f] or '-'}] | {_cell(s['median'], UNITS[f])} | {_cell(s['tail10'], UNITS[f])} | "
                   f"{_cell(s['worst'], UNITS[f])} |")
    below = [r.case for r in mine if r.case in ol and r.utilisation < ol[r.case].utilisation]
    late = [r.case for r in mine if timed_out(r)]
    out += ["", f"Below open loop's utilisation: {len(below)} of {len(mine)} cases"
            + (f" ({', '.join(below)})" if below else ""), ""]
    if late:
        out += [f"Timed out (left out of the spread): {len(late)} of {len(mine)} cases ({', '.join(late)})", ""]
    return out


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        from ..sweep.family import load_family
        docs = controller_docs(args.controllers, args.param)
        family = load_family(args.family, contact_block(args.contact))
        cases = family.cases
        if args.cases:
            words = [w for w in args.cases.split(",") if w]
            cases = tuple(c for c in cases if any(w in c.name for w in words))
            if not cases:
                raise RailgripError(f"--cases {args.cases!r}: no case of {args.family} matches")
        if args.traces and not any(args.traces in c.name for c in cases):
            raise RailgripError(f"--traces {args.traces!r}: no case of the bench matches")
        rows = run(cases, docs, args)
    except KeyboardInterrupt:
        return 130
    except (RailgripError, OSError) as err:
        print(f"railgrip bench-control: {err}", file=sys.stderr)
        return 2
    lines = [f"# {family.source}: {len(cases)} cases", ""]
    for label in [*docs, IDEAL, OPEN_LOOP]:
        lines += table(rows, label)
    text = "\n".join(lines)
    print(text)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "rows.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=ROW_FIELDS)
            writer.writeheader()
            for r in rows:
                writer.writerow(r.as_dict())
        (out / "table.md").write_text(text + "\n")
        try:
            from .bench_plot import write_utilisation_plot
            write_utilisation_plot(rows, out / "utilisation.png", f"{Path(family.source).name}: utilisation")
            if args.traces:
                from .bench_plot import write_case_traces
                write_case_traces(next(c for c in cases if args.traces in c.name), docs, out / "traces.png")
        except ImportError as err:
            print(f"railgrip bench-control: no plot ({err}; pip install 'railgrip[plot]')", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
