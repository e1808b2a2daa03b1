"""`railgrip`: one command for the simulator, its tools and the batch path.

    railgrip sim [--params FILE] [--record BAG] [--ros-args ...]     the node railgrip_sim
    railgrip drive SCENARIO [--ros-args ...]                         publish a scenario's torque on torque_cmd
    railgrip run SCENARIO --out BAG [--fast] [--plot PNG]            sim + driver over DDS, recorded, summarised
    railgrip record --out BAG [TOPIC ...] [--use-sim-time]           record topics of the graph
    railgrip play BAG [--rate R] [--clock] [--topics ...] [--loop]   replay a bag onto the graph
    railgrip inspect BAG [--json] [--plot PNG]                       topics, onset, vibrations, provenance
    railgrip simulate SCENARIO --out BAG                             headless batch run (no ROS)
    railgrip sweep SWEEP.yaml --out DIR [--workers N] [--scheduler ADDR]   parameter study on Dask (no ROS)
    railgrip bench-control CONTROLLER [--family FILE] [--out DIR]    a controller on the benchmark family (no ROS)
    railgrip antislip --controller TYPE [--params FILE]              an anti-slip controller node

Errors (bad file, bad parameter) print one line on stderr and exit with status 2.
"""

from __future__ import annotations

import importlib
import sys

# subcommand -> (module, what it does); modules are imported only when used, so `inspect`, `simulate` and
# `sweep` work without rclpy and a missing module is one clear line.
COMMANDS: dict[str, tuple[str, str]] = {
    "sim": ("railgrip_ros.sim_node", "run the simulator node railgrip_sim"),
    "drive": ("railgrip_ros.driver_node", "publish a scenario's torque profile on torque_cmd"),
    "run": ("railgrip_ros.run", "a scenario through DDS: sim + driver, recorded, onset summary"),
    "record": ("railgrip_ros.recorder", "record topics of the graph to an MCAP bag"),
    "play": ("railgrip_ros.player", "replay a bag onto the graph"),
    "inspect": ("railgrip_core.analysis.inspect_cmd", "topics, counts, onset, vibrations and provenance of a bag"),
    "antislip": ("railgrip_ros.antislip_node", "an anti-slip controller node: sensors/... and traction_demand in, "
                 "torque_cmd out"),
    "simulate": ("railgrip_core.runs.batch", "a scenario headless, as fast as possible, to a bag (no ROS)"),
    "sweep": ("railgrip_core.sweep.cli", "a parameter study: many headless runs on Dask, results.csv + map (no ROS)"),
    "bench-control": ("railgrip_core.studies.bench_cli", "an anti-slip controller on the benchmark family: a table "
                      "per case and the spread (no ROS)"),
}
_NEEDS_ROS = {"sim", "drive", "run", "record", "play", "antislip"}


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = ["usage: railgrip COMMAND [ARGS ...]   (railgrip COMMAND --help for its options)", "", "commands:"]
    lines += [f"  {name:<{width}}  {what}" for name, (_, what) in COMMANDS.items()]
    return "\n".join(lines)


def sim_main(argv: list[str]) -> int:
    """`railgrip sim [--params FILE] [--record BAG] [--ros-args ...]`: the node, with two shorthands."""
    import argparse

    ros_args: list[str] = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i + 1:]
    parser = argparse.ArgumentParser(prog="railgrip sim", description="The simulator node railgrip_sim. "
                                     "Any node parameter can also be set with --ros-args -p NAME:=VALUE.")
    parser.add_argument("--params", action="append", default=[], metavar="FILE",
                        help="ROS 2 parameter file (repeatable; later files win), e.g. config/emu_bo2222bo.yaml")
    parser.add_argument("--record", metavar="BAG", help="record every output and command to this .mcap file")
    parser.add_argument("--overwrite", action="store_true", help="let --record replace an existing file")
    parser.add_argument("--real-time-factor", type=float, metavar="R", help="sim s per wall s; 0 = flat out")
    args = parser.parse_args(argv)
    extra: list[str] = []
    tmp = None
    for path in args.params:
        problem = check_params_file(path)
        if problem:
            print(f"railgrip sim: {problem}", file=sys.stderr)
            return 2
        if tmp is None:
            import tempfile
            tmp = tempfile.TemporaryDirectory(prefix="railgrip_sim_")
        extra += ["--params-file", any_namespace(path, tmp.name)]
    if args.record:
        from railgrip_core.errors import OutputPathError
        from railgrip_core.bagio.output_path import check_output_path

        try:  # here already, before ROS starts; the node checks record_path again, however it was given
            check_output_path(args.record, "--record", args.overwrite)
        except OutputPathError as err:
            print(f"railgrip sim: {err}", file=sys.stderr)
            return 2
        extra += ["-p", f"record_path:={args.record}"]
    if args.overwrite:
        extra += ["-p", "record_overwrite:=true"]
    if args.real_time_factor is not None:
        extra += ["-p", f"real_time_factor:={float(args.real_time_factor)!r}"]
    for i, a in enumerate(ros_args):  # files given with --ros-args get the same early check
        if a == "--params-file" and i + 1 < len(ros_args):
            problem = check_params_file(ros_args[i + 1])
            if problem:
                print(f"railgrip sim: {problem}", file=sys.stderr)
                return 2
    from .sim_node import main

    try:
        return main(["railgrip_sim", "--ros-args", *extra, *ros_args])
    finally:
        if tmp is not None:
            tmp.cleanup()


def any_namespace(path: str, folder: str) -> str:
    """A copy of a params file whose `railgrip_sim:` section also applies in a namespace (`-r __ns:=/ws1`):
    rcl matches `railgrip_sim` only at the root, so the section is re-keyed `/**/railgrip_sim`."""
    import os

    import yaml

    from railgrip_core.model.params import NODE_NAME

    with open(path) as f:
        doc = yaml.safe_load(f)
    out = {k: v for k, v in doc.items() if k not in (NODE_NAME, "/" + NODE_NAME)}
    merged: dict = {}
    for key in (NODE_NAME, "/" + NODE_NAME):
        if isinstance(doc.get(key), dict):
            merged.update(doc[key].get("ros__parameters") or {})
    if merged:
        out["/**/" + NODE_NAME] = {"ros__parameters": merged}
    target = os.path.join(folder, f"{len(os.listdir(folder))}_{os.path.basename(path)}")
    with open(target, "w") as f:
        yaml.safe_dump(out, f, sort_keys=False)
    return target


def check_params_file(path: str) -> str | None:
    """Why rcl would refuse a params file, said plainly (rcl's own message is a parser trace); None if fine."""
    import yaml

    from railgrip_core.model.params import NODE_NAME

    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except OSError as err:
        return f"params file {path}: cannot be read ({err.strerror})"
    except yaml.YAMLError as err:
        return f"params file {path}: is not valid YAML ({' '.join(str(err).split())})"
    if not isinstance(doc, dict) or not any(
            isinstance(doc.get(k), dict) and isinstance(doc[k].get("ros__parameters"), dict)
            for k in (NODE_NAME, "/" + NODE_NAME, "/**")):
        return (f"params file {path}: needs a `{NODE_NAME}:` (or `/**:`) section with `ros__parameters:` "
                f"(found keys {sorted(doc) if isinstance(doc, dict) else type(doc).__name__})")
    return None


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0 if argv else 2
    if argv[0] in ("-V", "--version"):
        from railgrip_core import __version__
        print(f"railgrip {__version__}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"railgrip: unknown command {name!r}\n{usage()}", file=sys.stderr)
        return 2
    if name in _NEEDS_ROS:  # from here on a signal is a stop request, also while rclpy is still loading
        from .stopping import install

        install()
    if name == "sim":
        entry = None
    else:
        module_name = COMMANDS[name][0]
        try:
            module = importlib.import_module(module_name)
        except ImportError as err:
            hint = " (the ROS layer needs `pip install railgrip[ros]`)" if name in _NEEDS_ROS else ""
            print(f"railgrip {name}: cannot load {module_name}: {err}{hint}", file=sys.stderr)
            return 2
        entry = module.main
    try:
        if entry is None:
            try:
                return sim_main(rest)
            except ImportError as err:
                print(f"railgrip sim: cannot load the ROS layer: {err} (pip install railgrip[ros])", file=sys.stderr)
                return 2
        result = entry(rest)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
