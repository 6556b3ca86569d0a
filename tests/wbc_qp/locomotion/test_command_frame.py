"""CommandFrame: integration of the command, the EE target held in it, reach clipping."""

import copy
import math

import numpy as np
import pinocchio as pin
import pytest

from wbc_qp.locomotion import CommandFrame, ReachSet, clip_to_reach

SHOULDER = np.array([0.3, 0.0, 0.6])
REACH = ReachSet(radius=(0.25, 0.7), height=(0.1, 1.2))


def frame_at(x=1.0, y=-2.0, yaw=0.3, ground=0.05) -> CommandFrame:
    frame = CommandFrame(SHOULDER)
    ee = pin.SE3(pin.exp3(np.array([0.1, 0.2, 0.3])), np.array([x + 0.5, y, ground + 0.7]))
    frame.reset(x, y, yaw, ground, ee)
    return frame


def test_reset_stores_the_target_relative_to_the_frame():
    frame = frame_at()
    world = frame.ee_target()
    np.testing.assert_allclose(world.translation, [1.5, -2.0, 0.75], atol=1e-12)
    placement = frame.placement()
    np.testing.assert_allclose(placement.translation, [1.0, -2.0, 0.05])
    assert frame.heading()[0, 0] == pytest.approx(math.cos(0.3))
    assert not frame.heading().flags.writeable


def test_integration_follows_the_arc_and_carries_the_target():
    frame = frame_at(x=0.0, y=0.0, yaw=0.0, ground=0.0)
    rel = frame.ee_rel.copy()
    v, w = 0.4, 0.5
    n = 1000
    for _ in range(n):  # one full circle
        frame.integrate(v, w, 2 * math.pi / w / n)
    np.testing.assert_allclose(frame.xy, [0.0, 0.0], atol=1e-9)
    assert frame.yaw == pytest.approx(2 * math.pi)
    assert frame.ee_rel == rel  # the relative target is not moved by the frame
    frame.integrate(0.4, 0.0, 0.5)  # straight, along the heading
    np.testing.assert_allclose(frame.xy, [0.2, 0.0], atol=1e-9)


def test_integrate_rebinds_so_a_copy_is_independent():
    frame = frame_at()
    other = copy.copy(frame)
    frame.integrate(0.5, 0.2, 0.1)
    np.testing.assert_allclose(other.xy, [1.0, -2.0])
    assert other.yaw == 0.3


def test_hold_near_clamps_distance_and_yaw():
    frame = frame_at(x=1.0, y=0.0, yaw=1.0)
    frame.hold_near(np.array([0.0, 0.0]), 0.2, 0.3, 0.5)
    np.testing.assert_allclose(frame.xy, [0.3, 0.0])
    assert frame.yaw == pytest.approx(0.7)
    frame.hold_near(np.array([0.0, 0.0]), 0.2, 0.5, 0.6)  # within: unchanged
    np.testing.assert_allclose(frame.xy, [0.3, 0.0])
    assert frame.yaw == pytest.approx(0.7)


def test_move_to_keeps_the_relative_target():
    frame = frame_at()
    rel = frame.ee_rel.copy()
    frame.move_to(np.array([3.0, 4.0]), -1.0)
    assert frame.ee_rel == rel
    np.testing.assert_allclose(
        frame.ee_target().translation[:2],
        [3.0, 4.0]
        + np.array([[math.cos(-1.0), -math.sin(-1.0)], [math.sin(-1.0), math.cos(-1.0)]])
        @ rel.translation[:2],
    )


def test_deltas_accumulate_and_clip_to_the_reach_set():
    frame = frame_at()
    start = frame.ee_rel.copy()
    frame.apply_delta(np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.1]))
    np.testing.assert_allclose(frame.ee_rel.translation, start.translation + [0.01, 0.0, 0.0])
    np.testing.assert_allclose(
        frame.ee_rel.rotation, pin.exp3(np.array([0.0, 0.0, 0.1])) @ start.rotation
    )
    for _ in range(100):  # push far out: clipped to the shell
        frame.apply_delta(np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0]), REACH)
    d = frame.ee_rel.translation - SHOULDER
    assert np.linalg.norm(d) == pytest.approx(0.7)
    frame.ee_rel = pin.SE3(np.eye(3), np.array([0.3, 0.0, 5.0]))
    frame.clip_target(REACH)
    np.testing.assert_allclose(frame.ee_rel.translation, [0.3, 0.0, 1.2])
    np.testing.assert_allclose(clip_to_reach([0.3, 0.0, 0.7], SHOULDER, REACH), [0.3, 0.0, 0.85])


def test_set_ee_target_round_trips_through_the_world():
    frame = frame_at()
    target = pin.SE3(pin.exp3(np.array([0.0, 0.4, 0.0])), np.array([2.0, -1.5, 0.6]))
    frame.set_ee_target(target)
    assert frame.ee_target().isApprox(target, 1e-12)
    velocity = frame.ee_target_velocity(0.0, 0.5)
    lever = target.translation - frame.placement().translation
    np.testing.assert_allclose(velocity[:2], [-0.5 * lever[1], 0.5 * lever[0]])
    np.testing.assert_allclose(velocity[3:], [0.0, 0.0, 0.5])


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match=r"shoulder must have shape \(3,\)"):
        CommandFrame(np.zeros(2))
    with pytest.raises(ValueError, match="shoulder must be finite"):
        CommandFrame(np.array([0.0, math.nan, 0.0]))
    with pytest.raises(ValueError, match="ee_world must be a pinocchio.SE3"):
        frame_at().set_ee_target(np.eye(4))
