import math
from dataclasses import replace

import numpy as np
import pytest

from algorithms.control.pursuit import (
    CommandLimits,
    ControlPhase,
    PursuitController,
    PursuitControllerParams,
    TargetEstimate,
    tilt_for_velocity,
)
from algorithms.errors import ValidationError
from algorithms.types import NavdataSample


def nav(t=0.0, altitude=1.3, vx=0.0, vy=0.0):
    return NavdataSample(t, 0.0, 0.0, 0.0, altitude, vx, vy, 0.0)


def est(x=4.0, y=0.0, z=-0.42, vx=0.0, vy=0.0, bearing=None):
    return TargetEstimate(np.array([x, y, z]), np.array([vx, vy, 0.0]), bearing)


def run(ctrl, t, e, measured, **nav_kw):
    return ctrl.step(t, e, nav(t, **nav_kw), measured)


def test_tilt_inverts_the_drag_steady_state():
    # v = g tan(tilt) / c: at the desired speed and no velocity error the tilt is atan(c v / g)
    assert tilt_for_velocity(1.0, 1.0, 0.58, 0.1) == pytest.approx(math.atan(0.58 / 9.81))
    assert tilt_for_velocity(0.0, 1.0, 0.58, 0.1) == pytest.approx(-0.1)


def test_waits_without_an_estimate_then_pursues_on_the_first_box():
    c = PursuitController()
    assert run(c, 0.0, None, False).phase is ControlPhase.WAIT
    assert run(c, 0.0, None, False).command == (0.0, 0.0, 0.0, 0.0)
    assert run(c, 0.05, est(), True).phase is ControlPhase.PURSUE


def test_yaws_toward_the_target_and_closes_distance():
    p = PursuitControllerParams(command_slew_per_s=1e6)
    c = PursuitController(p)
    out = run(c, 0.0, est(x=7.0, y=1.0), True)
    roll, pitch, yaw, vz = out.command
    assert yaw > 0 and pitch > 0 and roll > 0  # target ahead, to the left: turn and fly there
    c2 = PursuitController(p)
    roll, pitch, yaw, _ = run(c2, 0.0, est(x=1.5, y=-0.3), True).command
    assert pitch < 0 and yaw < 0  # too close, on the right: back off, turn right


def test_commands_respect_limits_and_slew_rate():
    p = PursuitControllerParams(command_slew_per_s=2.0)
    c = PursuitController(p)
    run(c, 0.0, est(x=4.0), True)
    out = run(c, 0.05, est(x=30.0, y=20.0, z=5.0), True)
    prev = run(PursuitController(p), 0.0, est(x=4.0), True).command
    assert all(abs(a - b) <= 2.0 * 0.05 + 1e-12 for a, b in zip(out.command, prev))
    c = PursuitController(PursuitControllerParams(command_slew_per_s=1e6))
    out = run(c, 0.0, est(x=30.0, y=20.0, z=5.0), True)
    assert all(-1.0 <= v <= 1.0 for v in out.command)


def test_altitude_frames_the_person_at_any_distance_within_the_band():
    p = PursuitControllerParams(command_slew_per_s=1e6)
    # at 4 m the camera belongs 0.875 + 4 tan(6 deg) = 1.30 m up: hold there, whatever the
    # filter's (unreliable) height of the person says
    assert run(PursuitController(p), 0.0, est(z=-3.0), True, altitude=1.3).command[3] == \
        pytest.approx(0.0, abs=0.01)
    assert run(PursuitController(p), 0.0, est(z=3.0), True, altitude=0.9).command[3] > 0
    far = run(PursuitController(p), 0.0, est(x=8.0), True, altitude=1.3).command[3]
    assert far > 0  # farther away: climb to keep the person at the same image row
    high = run(PursuitController(p), 0.0, est(x=50.0), True, altitude=3.0).command[3]
    assert high < 0  # never above max_altitude_m


def test_turns_rather_than_slides_after_a_crossing_person():
    p = PursuitControllerParams(command_slew_per_s=1e6, lateral_speed_mps=0.3)
    slow = run(PursuitController(p), 0.0, est(x=4.0, vy=2.0), True).command
    fast = run(PursuitController(replace(p, lateral_speed_mps=2.0)), 0.0,
               est(x=4.0, vy=2.0), True).command
    assert 0 < slow[0] < fast[0]  # roll left, limited
    no_ff = run(PursuitController(replace(p, bearing_rate_feedforward=0.0)), 0.0,
                est(x=4.0, vy=2.0), True).command
    assert slow[2] > no_ff[2] == pytest.approx(0.0, abs=1e-9)  # yaw leads the crossing


def test_lost_target_hold_search_and_takeover():
    p = PursuitControllerParams(hold_after_s=0.2, search_after_s=1.0, takeover_frames=3,
                                command_slew_per_s=1e6)
    c = PursuitController(p)
    t = 0.0
    assert run(c, t, est(y=0.5, bearing=0.2), True).phase is ControlPhase.PURSUE
    phases = []
    for _ in range(30):  # 1.5 s without a box
        t += 0.05
        phases.append(run(c, t, est(y=0.5), False))
    names = [o.phase for o in phases]
    assert names[0] is ControlPhase.PURSUE  # coasting on the prediction first
    assert ControlPhase.HOLD in names and names[-1] is ControlPhase.SEARCH
    assert phases[-1].command[2] > 0  # searching toward the left, where it was last seen
    assert phases[-1].command[1] == pytest.approx(0.0, abs=1e-9)  # on the spot (no velocity)
    got = []
    for _ in range(4):
        t += 0.05
        got.append(run(c, t, est(y=-0.5, bearing=-0.1), True).phase)
    assert got[:2] == [ControlPhase.REACQUIRE] * 2 and got[2] is ControlPhase.PURSUE


def test_bad_inputs_are_named():
    with pytest.raises(ValidationError, match="min_altitude_m"):
        PursuitControllerParams(min_altitude_m=3.0, max_altitude_m=2.0)
    with pytest.raises(ValidationError, match="min_distance_m"):
        PursuitControllerParams(desired_distance_m=2.0, min_distance_m=3.0)
    with pytest.raises(ValidationError, match="control_yaw_rad_s"):
        CommandLimits(control_yaw_rad_s=0.0)
    with pytest.raises(ValidationError, match="position_robot_m"):
        TargetEstimate(np.array([np.nan, 0, 0]), np.zeros(3))
    assert TargetEstimate.from_arrays([np.nan] * 3, [0, 0, 0]) is None
    c = PursuitController()
    c.step(1.0, None, None, False)
    with pytest.raises(ValidationError, match="backwards"):
        c.step(0.5, None, None, False)
