"""Points of the loss-of-adhesion maps over mu0 x the torque ramp (config/sweeps/polach_onset*.yaml, the tables
in docs/contact_models.md), repeated: the same run through the sweep's own task gives the table's values to the
bit, under each law."""

import pytest

from railgrip_core.sweep.spec import load_sweep
from railgrip_core.sweep.task import RunTask, run_task

# (sweep, mu0 factor, torque_scale) -> (onset_time [s], onset_torque [N·m]) of the results.csv in the docs
POINTS = {
    ("polach_onset", 1.0, 1.0): (4.4910000000000005, 22953.744444603217),
    ("polach_onset", 0.8, 1.0): (3.712, 18972.18888887437),
    ("polach_onset_paper_law", 1.0, 1.0): (4.232, 21629.96666666004),
    ("polach_onset_paper_law", 0.8, 1.0): (3.375, 17249.744444416137),
}


@pytest.mark.parametrize("point", list(POINTS))
def test_a_point_of_the_map_repeats(point):
    from railgrip_core.sweep.variation import scenario_for
    name, factor, scale = point
    spec = load_sweep(f"config/sweeps/{name}.yaml")
    (plan,) = [p for p in spec.runs() if p.values == {"track.0.factor": factor, "torque_scale": scale}]
    scenario = scenario_for(spec.scenario_doc, spec.scenario_path.parent, str(spec.scenario_path),
                            list(spec.knobs), plan.values)
    result = run_task(RunTask(plan.run_id, scenario, ("onset_time", "onset_torque"), None))
    assert result.error == ""
    assert (result.metrics["onset_time"], result.metrics["onset_torque"]) == POINTS[point]
