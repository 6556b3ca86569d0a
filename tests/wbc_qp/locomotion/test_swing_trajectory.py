import numpy as np
import pytest

from wbc_qp.locomotion import SwingTrajectory

START = np.array([0.30, 0.15, 0.02])
TARGET = np.array([0.42, 0.11, 0.05])
DURATION = 0.2
# off the apex junction at 0.5 (C2, not C3: a central difference there is only O(h))
PHASES = np.linspace(0.013, 0.987, 40)


def finite_difference(trajectory, phase, h=1e-6):
    """Central differences in time of position and velocity at ``phase``."""
    dp = h / trajectory.duration
    plus, minus = trajectory.evaluate(phase + dp), trajectory.evaluate(phase - dp)
    return (plus.position - minus.position) / (2 * h), (plus.velocity - minus.velocity) / (2 * h)


def check_derivatives(trajectory, phases):
    for phase in phases:
        state = trajectory.evaluate(phase)
        velocity, acceleration = finite_difference(trajectory, phase)
        np.testing.assert_allclose(state.velocity, velocity, atol=1e-6, rtol=1e-6)
        np.testing.assert_allclose(state.acceleration, acceleration, atol=1e-4, rtol=1e-6)


def test_velocity_and_acceleration_are_time_derivatives():
    trajectory = SwingTrajectory(START, TARGET, DURATION, apex_height=0.08)
    check_derivatives(trajectory, PHASES)
    # the derivatives are with respect to time, not phase: halving the duration doubles them
    fast = SwingTrajectory(START, TARGET, DURATION / 2, apex_height=0.08)
    np.testing.assert_allclose(fast.evaluate(0.3).velocity, 2 * trajectory.evaluate(0.3).velocity)
    np.testing.assert_allclose(
        fast.evaluate(0.3).acceleration, 4 * trajectory.evaluate(0.3).acceleration
    )


def test_endpoints_start_at_liftoff_and_land_on_target_at_rest():
    trajectory = SwingTrajectory(START, TARGET, DURATION)
    first, last = trajectory.evaluate(0.0), trajectory.evaluate(1.0)
    np.testing.assert_allclose(first.position, START, atol=1e-12)
    np.testing.assert_allclose(last.position, TARGET, atol=1e-12)
    for state in (first, last):
        np.testing.assert_allclose(state.velocity, 0.0, atol=1e-10)
        np.testing.assert_allclose(state.acceleration, 0.0, atol=1e-8)
    # clipped outside [0, 1]
    np.testing.assert_allclose(trajectory.evaluate(1.5).position, TARGET, atol=1e-12)
    np.testing.assert_allclose(trajectory.evaluate(-0.5).position, START, atol=1e-12)


def test_apex_height_at_mid_swing():
    trajectory = SwingTrajectory(START, TARGET, DURATION, apex_height=0.08)
    phases = np.linspace(0, 1, 2001)
    z = np.array([trajectory.evaluate(p).position[2] for p in phases])
    assert trajectory.apex == pytest.approx(TARGET[2] + 0.08)
    assert z.max() == pytest.approx(TARGET[2] + 0.08, abs=1e-12)
    assert phases[np.argmax(z)] == pytest.approx(0.5, abs=1e-3)
    assert trajectory.evaluate(0.5).velocity[2] == pytest.approx(0.0, abs=1e-12)
    # horizontal motion is monotone toward the target (no overshoot)
    x = np.array([trajectory.evaluate(p).position[0] for p in phases])
    assert np.all(np.diff(x) >= 0)


@pytest.mark.parametrize("phase", [0.3, 0.7], ids=["before-apex", "after-apex"])
@pytest.mark.parametrize("dz", [0.0, 0.03], ids=["same-height", "higher"])
def test_retarget_keeps_state_continuous(phase, dz):
    trajectory = SwingTrajectory(START, TARGET, DURATION)
    before = trajectory.evaluate(phase)
    early = trajectory.evaluate(0.5 * phase)
    new_target = TARGET + np.array([0.05, -0.04, dz])
    trajectory.retarget(new_target, phase)
    after = trajectory.evaluate(phase)
    np.testing.assert_allclose(after.position, before.position, atol=1e-12)
    np.testing.assert_allclose(after.velocity, before.velocity, atol=1e-10)
    np.testing.assert_allclose(after.acceleration, before.acceleration, atol=1e-8)
    np.testing.assert_allclose(trajectory.evaluate(0.5 * phase).position, early.position)
    last = trajectory.evaluate(1.0)
    np.testing.assert_allclose(last.position, new_target, atol=1e-12)
    np.testing.assert_allclose(last.velocity, 0.0, atol=1e-9)
    np.testing.assert_array_equal(trajectory.target, new_target)
    check_derivatives(trajectory, PHASES[PHASES > phase + 0.01])
    if phase < 0.5:  # the new apex is still reached at mid-swing
        assert trajectory.evaluate(0.5).position[2] == pytest.approx(new_target[2] + 0.08)


def test_validation():
    with pytest.raises(ValueError, match="duration must be > 0"):
        SwingTrajectory(START, TARGET, 0.0)
    with pytest.raises(ValueError, match="apex_height must be >= 0"):
        SwingTrajectory(START, TARGET, DURATION, apex_height=-0.01)
    with pytest.raises(ValueError, match=r"start must have shape \(3,\)"):
        SwingTrajectory(START[:2], TARGET, DURATION)
    with pytest.raises(ValueError, match="target must be finite"):
        SwingTrajectory(START, [0.0, np.nan, 0.0], DURATION)
    trajectory = SwingTrajectory(START, TARGET, DURATION)
    with pytest.raises(ValueError, match="phase must be finite"):
        trajectory.evaluate(np.nan)
    with pytest.raises(ValueError, match=r"phase must be in \[0, 1\) to re-target"):
        trajectory.retarget(TARGET, 1.0)
