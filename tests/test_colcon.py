"""railgrip as a ROS 2 package: `colcon build` (colcon-core + colcon-ros from PyPI, no ROS install) of this
tree in a temporary workspace, the installed layout `ros2 run` and `ros2 launch` rely on, the launch files
against it, and the installed `sim` executable run from a sourced `install/setup.sh` into a readable bag.

The package must be built as `ros.ament_python`: if colcon fell back to plain Python (it does so silently,
e.g. on a package.xml that catkin_pkg rejects) the AMENT_PREFIX_PATH hook is missing and `ros2 run` would not
find the package, so that is checked first.
"""

from __future__ import annotations

import ast
import importlib.metadata
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, needs_ros
from railgrip_core.bagio.bag import read_bag
from railgrip_core.bagio.topics import STATE_TOPICS
from railgrip_ros.cli import COMMANDS

pytestmark = pytest.mark.colcon

PACKAGE = "railgrip"
COLCON = Path(sys.executable).parent / "colcon"
# what a clone needs to build; the rest (venv, git, bags, caches) stays behind
LEAVE_OUT = shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "*.egg-info", "__pycache__",
                                   ".pytest_cache", "bags", "tests", "bench")


def ros_executables() -> list[str]:
    """ROS_EXECUTABLES of setup.py, read without running it."""
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and [t.id for t in node.targets if isinstance(t, ast.Name)] == [
                "ROS_EXECUTABLES"]:
            return list(ast.literal_eval(node.value))
    raise AssertionError("setup.py has no ROS_EXECUTABLES")


def clean_env(**extra: str) -> dict[str, str]:
    """This interpreter's environment without any sourced workspace, its venv first on PATH: the installed
    executables start with `#!/usr/bin/env python3`, as in a ROS shell where python3 is the one with rclpy."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH", "PYTHONPATH")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.update(extra)
    return env


def sourced(ws: Path, script: str, env: dict[str, str] | None = None, timeout: float = 120):
    """Run a bash script in `ws` after `. install/setup.sh`, as a ROS user's shell would."""
    return subprocess.run(["bash", "-c", f". install/setup.sh\nset -eu\n{script}"], cwd=ws, env=env or clean_env(),
                          capture_output=True, text=True, timeout=timeout)


def colcon_build(ws: Path, *options: str) -> str:
    """ws/src/railgrip (a copy of this tree) built with `colcon build OPTIONS`; colcon's log of the build."""
    if not COLCON.exists():
        pytest.fail(f"{COLCON} missing: colcon-core and colcon-ros are in the `test` extra (pip install -e .[test])")
    shutil.copytree(REPO, ws / "src" / PACKAGE, ignore=LEAVE_OUT)
    build = subprocess.run([str(COLCON), "--log-base", "log", "build", "--base-paths", "src", *options], cwd=ws,
                           env=clean_env(), capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    return (ws / "log" / "latest_build" / "logger_all.log").read_text()


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    ws = tmp_path_factory.mktemp("ws")
    return ws, colcon_build(ws)


def test_colcon_builds_it_as_an_ament_python_package(workspace):
    ws, log = workspace
    assert f"Package 'src/{PACKAGE}' with type 'ros.ament_python' and name '{PACKAGE}'" in log
    prefix = ws / "install" / PACKAGE
    assert (prefix / "share" / PACKAGE / "hook" / "ament_prefix_path.dsv").exists()  # only colcon-ros writes it
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).exists()
    r = sourced(ws, 'echo "$AMENT_PREFIX_PATH"\npython3 -c "import railgrip_core; print(railgrip_core.__file__)"')
    assert r.returncode == 0, r.stderr
    ament, core = r.stdout.split()
    assert ament.split(os.pathsep)[0] == str(prefix)
    assert Path(core).is_relative_to(prefix)  # the sourced shell runs the installed copy, not the source tree


def test_the_installed_layout(workspace):
    ws, _ = workspace
    prefix = ws / "install" / PACKAGE
    lib = prefix / "lib" / PACKAGE
    executables = sorted(p.name for p in lib.iterdir())
    assert executables == sorted([*ros_executables(), "railgrip"])
    assert all(os.access(lib / name, os.X_OK) for name in executables)
    assert set(ros_executables()) <= set(COMMANDS)  # each runs the `railgrip` subcommand of its name
    share = prefix / "share" / PACKAGE
    assert (share / "package.xml").read_bytes() == (REPO / "package.xml").read_bytes()
    for pattern in ("launch/*.launch.py", "config/*.yaml", "config/scenarios/*.yaml", "config/foxglove/*.json"):
        source = sorted(p.relative_to(REPO) for p in REPO.glob(pattern))
        assert source and sorted(p.relative_to(share) for p in share.glob(pattern)) == source, pattern
    # the ROS names stay off a pip user's PATH: the wheel's one console script is `railgrip`
    scripts = [ep.name for ep in importlib.metadata.distribution(PACKAGE).entry_points
               if ep.group == "console_scripts"]
    assert scripts == ["railgrip"]


def launch_references(path: Path) -> tuple[set[str], set[tuple[str, ...]]]:
    """The executables a launch file starts (`Node(package="railgrip", executable=...)`) and the package-share
    paths it names (`os.path.join(SHARE, "config", ...)`), read from its syntax tree."""
    tree = ast.parse(path.read_text(), str(path))
    executables, paths = set(), set()
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        kw = {k.arg: k.value for k in node.keywords}
        if getattr(node.func, "id", None) == "Node":
            assert isinstance(kw.get("package"), ast.Constant) and kw["package"].value == PACKAGE, ast.dump(node)
            assert isinstance(kw.get("executable"), ast.Constant), f"{path.name}: executable not a literal"
            executables.add(kw["executable"].value)
        if (getattr(node.func, "attr", None) == "join" and node.args and getattr(node.args[0], "id", None) == "SHARE"):
            assert all(isinstance(a, ast.Constant) for a in node.args[1:]), f"{path.name}: share path not literal"
            paths.add(tuple(a.value for a in node.args[1:]))
    return executables, paths


def test_the_launch_files_name_what_is_installed(workspace):
    ws, _ = workspace
    prefix = ws / "install" / PACKAGE
    files = sorted((prefix / "share" / PACKAGE / "launch").glob("*.launch.py"))
    assert {f.name for f in files} == {"sim.launch.py", "sim_drive.launch.py"}
    started = set()
    for f in files:
        code = compile(f.read_text(), str(f), "exec")
        assert "generate_launch_description" in code.co_names
        executables, paths = launch_references(f)
        assert executables and paths, f.name
        started |= executables
        for exe in executables:
            assert os.access(prefix / "lib" / PACKAGE / exe, os.X_OK), f"{f.name}: no executable {exe}"
        for parts in paths:
            assert (prefix / "share" / PACKAGE).joinpath(*parts).is_file(), f"{f.name}: no {'/'.join(parts)}"
    assert {"sim", "drive"} <= started


@needs_ros
@pytest.mark.ros
def test_the_installed_sim_runs_into_a_readable_bag(workspace, ros_env, tmp_path):
    ws, _ = workspace
    bag = tmp_path / "colcon_sim.mcap"
    # find the executable as `ros2 run railgrip sim` does: the first AMENT_PREFIX_PATH entry holding the package
    script = f"""
for prefix in $(echo "$AMENT_PREFIX_PATH" | tr ':' ' '); do
  if [ -e "$prefix/share/ament_index/resource_index/packages/{PACKAGE}" ]; then break; fi
done
"$prefix/lib/{PACKAGE}/sim" --params "$prefix/share/{PACKAGE}/config/emu_bo2222bo.yaml" --record {bag} \\
  --real-time-factor 0 --ros-args -p stop_time:=0.2 --log-level warn
"""
    r = sourced(ws, script, env=clean_env(**{k: v for k, v in ros_env.items() if k.startswith("ROS_")}))
    assert r.returncode == 0, r.stdout + r.stderr
    run = read_bag(bag)
    for topic in STATE_TOPICS:
        series = run[topic]
        assert len(series.t) == 200 and series.t[-1] == pytest.approx(0.2), topic  # 0.2 s at 1 kHz
    assert run.metadata["railgrip"]["source"].startswith("railgrip_sim")


def test_symlink_install_works_too(tmp_path):
    """`colcon build --symlink-install` (setuptools runs in a folder of symlinks: pyproject.toml must be among
    them) installs symlinks to the source, and the executables run from them."""
    colcon_build(tmp_path, "--symlink-install")
    lib = tmp_path / "install" / PACKAGE / "lib" / PACKAGE
    assert (lib / "sim").is_symlink() and sorted(p.name for p in lib.iterdir()) == sorted(
        [*ros_executables(), "railgrip"])
    r = sourced(tmp_path, f'python3 -c "import railgrip_core; print(railgrip_core.__file__)"\n'
                          f'"$AMENT_PREFIX_PATH/lib/{PACKAGE}/inspect" --help')
    assert r.returncode == 0, r.stderr
    core = Path(r.stdout.splitlines()[0])
    assert core.resolve().is_relative_to(tmp_path / "src" / PACKAGE)  # edits in src/ take effect unbuilt
    assert "usage: railgrip inspect" in r.stdout


def test_package_xml_is_one_catkin_pkg_accepts():
    """catkin_pkg (what colcon-ros reads it with) validates it; a rejected one makes colcon build the tree as
    plain Python without a word (checked above by the build type and the hook)."""
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(REPO / "package.xml"))  # validates: raises on e.g. an email like a@b.c
    assert pkg.package_format == 3 and pkg.get_build_type() == "ament_python" and pkg.name == PACKAGE
    assert pkg.version == importlib.metadata.version(PACKAGE)  # the same version as pyproject.toml
    assert {"rclpy", "std_msgs", "sensor_msgs", "rosgraph_msgs", "diagnostic_msgs", "std_srvs"} <= {
        d.name for d in pkg.exec_depends}
