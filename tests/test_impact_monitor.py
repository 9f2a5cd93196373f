"""The ImpactMonitor's rule for bodies out of contact at the start (docs/method.md,
"Which contacts are impacts"), in closed loop with the real plant."""

import numpy as np
import pytest

from conftest import SCENARIOS, drop_run
from fall_diagram.scenario import load_scenario


@pytest.mark.parametrize("time_step", [0.0005, 0.001])
def test_a_standing_robot_settling_onto_its_pads_does_not_impact(time_step):
    """At the start of a standing scenario the soles' pads carry less than the impact
    threshold for the first step or two (at 0.5 ms: 2.8 N at the monitor's first update,
    against 5 N): the soles were out of contact for no time, so they do not impact, at
    0.5 ms as at 1 ms."""
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "push_forward.yaml")
    s.plant.time_step = time_step
    r = run(s, "stiff", duration=0.02, record=False)
    logs, robot = r.logs, r.fall.robot
    soles = [k for k, b in enumerate(robot.impact_bodies) if b.name.endswith("sole")]
    assert np.all(logs["contact_forces"][-1, soles] > s.controller.impact_force_threshold)
    assert np.all(logs["impact_times"][-1, soles] < 0), logs["impact_times"][-1]


def test_a_dropped_robot_still_impacts_at_the_touchdown():
    """The soles of a 1 m drop, out of contact from the start for the 0.45 s of flight,
    impact at the touchdown."""
    r = drop_run("stiff")
    robot = r.fall.robot
    soles = [k for k, b in enumerate(robot.impact_bodies) if b.name.endswith("sole")]
    times = r.logs["impact_times"][-1, soles]
    assert np.all(np.abs(times - 0.4515) < 0.01), times
