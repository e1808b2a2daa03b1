"""pytest plugin `railgrip` (entry point ``pytest11``): run a test once per recorded bag.

Two ways to choose the bags, both giving the fixture ``railgrip_bag`` (a `railgrip_core.runs.run.Run`) and
``railgrip_bag_path`` (its path), one test per bag, the file name as the test id::

    @pytest.mark.railgrip_bags("bags/*.mcap")          # globs, relative to the rootdir (where pytest.ini /
    def test_grip(railgrip_bag):                        # pyproject.toml is); absolute paths work too
        assert_no_slip(railgrip_bag)

    pytest --railgrip-bags 'runs/2026-*.mcap'           # for tests that use the fixture without the marker

The option, when given, replaces the marker's globs (so a suite written for the reference bags can be
pointed at today's recordings).  A glob that matches nothing gives one skipped test saying so.  A bag that
cannot be read fails its test with the reader's message (file and what is wrong), not a traceback; a cut
bag is read up to its last complete chunk and its test carries the `BagRecoveryWarning`.

Nothing here imports ROS; numpy and the reader are imported only by tests that use the fixtures.
"""

from __future__ import annotations

import glob
import os
import warnings
from pathlib import Path

import pytest

MARKER = "railgrip_bags"


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("railgrip", "railgrip recorded-run tests")
    group.addoption("--railgrip-bags", action="append", default=[], metavar="GLOB",
                    help="bags (globs, repeatable) to run every test using the `railgrip_bag` fixture on; "
                         "overrides @pytest.mark.railgrip_bags")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", f"{MARKER}(*globs): run the test once per bag matching the globs (relative to the rootdir), "
                   "with the bag as the `railgrip_bag` fixture")


def bag_paths(patterns, root) -> tuple[list[Path], list[str]]:
    """(sorted unique files matching the globs, the globs that matched nothing); relative globs from `root`."""
    found: dict[str, Path] = {}
    empty = []
    for pattern in patterns:
        pattern = os.fspath(pattern)
        full = pattern if os.path.isabs(pattern) else os.path.join(os.fspath(root), pattern)
        matches = sorted(glob.glob(full, recursive=True))
        if not matches:
            empty.append(pattern)
        for m in matches:
            found.setdefault(os.path.realpath(m), Path(m))
    return sorted(found.values(), key=lambda p: (p.name, str(p))), empty


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    uses = {"railgrip_bag", "railgrip_bag_path"} & set(metafunc.fixturenames)
    if not uses:
        return
    patterns = list(metafunc.config.getoption("--railgrip-bags") or [])
    if not patterns:
        for mark in metafunc.definition.iter_markers(MARKER):
            patterns.extend(mark.args)
    if not patterns:
        raise pytest.UsageError(
            f"{metafunc.definition.nodeid} uses `{sorted(uses)[0]}` but no bags were chosen: add "
            f"@pytest.mark.{MARKER}('bags/*.mcap') or run pytest with --railgrip-bags GLOB")
    paths, empty = bag_paths(patterns, metafunc.config.rootpath)
    params = [pytest.param(p, id=p.name) for p in paths]
    if not params:
        params = [pytest.param(None, id="no-bags", marks=pytest.mark.skip(
            reason=f"no bags match {', '.join(map(repr, empty))} (relative to {metafunc.config.rootpath})"))]
    metafunc.parametrize("railgrip_bag_path", params, indirect=True, scope="function")


@pytest.fixture
def railgrip_bag_path(request: pytest.FixtureRequest) -> Path:
    """The path of the bag this test instance runs on."""
    return request.param


@pytest.fixture(scope="session")
def _railgrip_run_cache() -> dict:
    return {}


@pytest.fixture
def railgrip_bag(railgrip_bag_path: Path, _railgrip_run_cache: dict):
    """The bag of this test instance as a `railgrip_core.runs.run.Run` (read once per session and path)."""
    from .errors import BagError
    from .runs.run import load_run

    from .bagio.bag import BagRecoveryWarning

    key = os.path.realpath(railgrip_bag_path)
    if key not in _railgrip_run_cache:
        try:
            _railgrip_run_cache[key] = load_run(railgrip_bag_path)  # warns if the bag was cut
        except BagError as err:
            _railgrip_run_cache[key] = err
    else:
        cached = _railgrip_run_cache[key]
        if not isinstance(cached, BagError) and cached.recovered:  # every test on a cut bag says so
            warnings.warn(BagRecoveryWarning(f"{cached.path}: " + "; ".join(cached.notes)), stacklevel=2)
    cached = _railgrip_run_cache[key]
    if isinstance(cached, BagError):
        pytest.fail(f"railgrip bag unusable: {cached}", pytrace=False)
    return cached
