"""A run: a scenario run headless (`scenario`, `batch`), a recorded run loaded (`run`, `axles`),
re-simulated (`resim`, `vehicle_resim`), and its events (`events`: onset, vibration intervals,
thresholds).

`railgrip_core.runs.load_run` and the run's types are handed on from `railgrip_core.runs.run`
(the public import path the README promises)."""

from .run import Axle, Run, RunWarning, Series, load_run, where  # noqa: F401

__all__ = ["Axle", "Run", "RunWarning", "Series", "load_run", "where"]
