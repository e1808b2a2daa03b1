"""`railgrip inspect` and `railgrip simulate` need no ROS: they run in an interpreter where rclpy cannot be
imported (the core install, `pip install railgrip` without the `ros` extra), and the house keeps its one
direction: railgrip_core never imports railgrip_ros."""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap

from conftest import REPO

# A child interpreter in which every ROS 2 Python package is missing, as in a core-only install, whatever
# the test venv holds.  Then the `railgrip` command itself, unchanged, runs the given arguments.
NO_ROS = textwrap.dedent("""\
    import importlib.abc, sys

    ROS = ("rclpy", "rosidl_runtime_py", "rosidl_parser", "std_msgs", "sensor_msgs", "rosgraph_msgs",
           "diagnostic_msgs", "std_srvs", "builtin_interfaces", "rcl_interfaces")

    class RefuseRos(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ROS:
                raise ModuleNotFoundError(f"No module named {name!r} (blocked: core-only test)", name=name)
            return None

    sys.meta_path.insert(0, RefuseRos())
    if sys.argv[1] == "import":  # import MODULE ...
        import importlib
        for module in sys.argv[2:]:
            importlib.import_module(module)
        print("imported", *sys.argv[2:])
    else:  # a `railgrip` command line
        from railgrip_ros.cli import main
        code = main(sys.argv[1:])
        leaked = sorted(m for m in sys.modules if m.split(".")[0] in ROS)
        print("ROS modules loaded:", leaked)
        sys.exit(code)
""")


def no_ros(*args, cwd=REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", NO_ROS, *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def test_the_blocker_blocks():
    """Without this the tests below could pass in a venv that simply has rclpy."""
    r = no_ros("import", "railgrip_ros.sim_node")
    assert r.returncode != 0 and "blocked: core-only test" in r.stderr


def test_the_core_command_modules_import_without_ros():
    modules = ["railgrip_core.analysis.inspect_cmd", "railgrip_core.analysis.plot", "railgrip_core.runs.batch", "railgrip_ros.cli"]
    r = no_ros("import", *modules)
    assert r.returncode == 0, r.stderr


def test_inspect_and_simulate_run_without_ros(tmp_path):
    r = no_ros("inspect", REPO / "bags" / "paper_emu.mcap")
    assert r.returncode == 0, r.stderr
    assert "onset of friction slip" in r.stdout and "ROS modules loaded: []" in r.stdout
    scenario = tmp_path / "short.yaml"
    scenario.write_text(f"parameters: {REPO / 'config' / 'emu_bo2222bo.yaml'}\nduration: 0.5\n"
                        "torque: [[0.0, 0.0], [0.5, 32000.0]]\n")
    bag = tmp_path / "short.mcap"
    r = no_ros("simulate", scenario, "--out", bag)
    assert r.returncode == 0, r.stderr
    assert "ROS modules loaded: []" in r.stdout
    r = no_ros("inspect", bag, "--json")
    assert r.returncode == 0 and '"/wheel_speed": {' in r.stdout, r.stderr


def test_the_node_says_what_is_missing_without_ros():
    """Without rclpy `railgrip sim` fails with one line naming the extra, not a traceback."""
    r = no_ros("sim", "--real-time-factor", "0")
    assert r.returncode == 2 and "railgrip[ros]" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_railgrip_core_never_imports_railgrip_ros():
    """The one direction of the house: core is below the ROS layer (static, so lazy imports count too)."""
    for path in sorted((REPO / "railgrip_core").rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            names = ([alias.name for alias in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
            for name in names:
                assert not name.startswith(("railgrip_ros", "rclpy")), f"{path.name} imports {name}"
