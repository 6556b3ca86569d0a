import math

import numpy as np
import pytest

from wbc_qp.locomotion import FootholdPlanner

HIPS = {"FL": (0.35, 0.12), "FR": (0.35, -0.12), "RL": (-0.35, 0.12), "RR": (-0.35, -0.12)}
T_STANCE = 0.3


def rot(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def state(**overrides):
    kwargs = dict(
        base_position=np.array([1.0, -2.0, 0.5]),
        base_yaw=0.4,
        base_velocity=np.zeros(3),
        command_velocity=np.zeros(2),
        command_yaw_rate=0.0,
        time_to_touchdown=0.1,
        stance_duration=T_STANCE,
    )
    kwargs.update(overrides)
    return kwargs


def test_zero_velocity_lands_under_the_hip():
    planner = FootholdPlanner(HIPS, ground_height=0.02, foot_height=0.04)
    s = state()
    for leg, hip in HIPS.items():
        foothold = planner.plan(leg, **s)
        expected = s["base_position"][:2] + rot(s["base_yaw"]) @ np.array(hip)
        np.testing.assert_allclose(foothold.position, [*expected, 0.06], atol=1e-12)
        np.testing.assert_allclose(foothold.hip, [*expected, 0.02], atol=1e-12)
        assert not foothold.clamped


def test_forward_velocity_steps_ahead_by_half_the_stance():
    planner = FootholdPlanner(HIPS, k_v=0.1)
    v = 0.5
    yaw = 0.4
    forward = rot(yaw) @ np.array([1.0, 0.0])
    s = state(
        base_yaw=yaw, command_velocity=np.array([v, 0.0]), base_velocity=np.append(v * forward, 0)
    )
    still = planner.plan("FL", **state(base_yaw=yaw)).position[:2]
    for t_td in (0.0, 0.12):
        foothold = planner.plan("FL", **{**s, "time_to_touchdown": t_td})
        # the hip moves on during the rest of the swing, then the foot lands v T_st / 2 ahead
        np.testing.assert_allclose(foothold.hip[:2], still + v * t_td * forward, atol=1e-12)
        np.testing.assert_allclose(
            foothold.position[:2], still + v * (t_td + T_STANCE / 2) * forward, atol=1e-12
        )


def test_velocity_feedback_steps_further_when_too_fast():
    planner = FootholdPlanner(HIPS, k_v=0.1)
    s = state(base_yaw=0.0, command_velocity=np.array([0.3, 0.0]))
    on_speed = planner.plan("RL", **{**s, "base_velocity": np.array([0.3, 0.0, 0.0])})
    too_fast = planner.plan("RL", **{**s, "base_velocity": np.array([0.5, 0.1, 0.0])})
    np.testing.assert_allclose(
        too_fast.position[:2] - on_speed.position[:2], 0.1 * np.array([0.2, 0.1]), atol=1e-12
    )


def test_step_is_clamped_to_the_reach():
    planner = FootholdPlanner(HIPS, k_v=0.5, max_step=0.3)
    s = state(command_velocity=np.array([0.6, 0.0]), base_velocity=np.array([-3.0, 4.0, 0.0]))
    foothold = planner.plan("FR", **s)
    step = foothold.position[:2] - foothold.hip[:2]
    assert foothold.clamped
    assert np.linalg.norm(step) == pytest.approx(0.3)
    unclamped = FootholdPlanner(HIPS, k_v=0.5, max_step=10.0).plan("FR", **s)
    raw = unclamped.position[:2] - unclamped.hip[:2]
    assert np.linalg.norm(raw) > 0.3 and not unclamped.clamped
    np.testing.assert_allclose(step / 0.3, raw / np.linalg.norm(raw), atol=1e-12)  # same direction


def test_yaw_rate_moves_front_and_hind_feet_sideways_in_opposite_directions():
    planner = FootholdPlanner(HIPS)
    s = state(base_yaw=0.0, time_to_touchdown=0.0, command_yaw_rate=0.8)
    offsets = {
        leg: planner.plan(leg, **s).position[:2]
        - planner.plan(leg, **state(base_yaw=0.0)).position[:2]
        for leg in HIPS
    }
    for front, hind in (("FL", "RL"), ("FR", "RR")):
        assert offsets[front][1] > 0.02 and offsets[hind][1] < -0.02
    for front, hind in (("FL", "RR"), ("FR", "RL")):  # diagonal hips: opposite exactly
        np.testing.assert_allclose(offsets[front], -offsets[hind], atol=1e-12)
    # the hip's arc over half the stance: about its tangential velocity w x r times T_st / 2
    r = np.array(HIPS["FL"])
    np.testing.assert_allclose(offsets["FL"], (rot(0.8 * T_STANCE / 2) - np.eye(2)) @ r, atol=1e-12)
    np.testing.assert_allclose(
        offsets["FL"], 0.8 * np.array([-r[1], r[0]]) * T_STANCE / 2, atol=3e-3
    )


def test_ground_height_callable():
    planner = FootholdPlanner(HIPS, ground_height=lambda x, y: 0.1 * x, foot_height=0.04)
    foothold = planner.plan("FL", **state())
    assert foothold.position[2] == pytest.approx(0.1 * foothold.position[0] + 0.04)
    bad = FootholdPlanner(HIPS, ground_height=lambda x, y: math.nan)
    with pytest.raises(ValueError, match="ground_height must be finite"):
        bad.plan("FL", **state())


def test_target_is_frozen_for_the_last_part_of_the_swing():
    planner = FootholdPlanner(HIPS, freeze_fraction=0.15)
    slow = state(base_velocity=np.array([0.1, 0.0, 0.0]))
    fast = state(base_velocity=np.array([0.6, 0.0, 0.0]))
    early = planner.target("FL", 0.5, **slow)
    moved = planner.target("FL", 0.8, **fast)
    assert not np.allclose(early.position, moved.position)  # still tracking at 80 %
    frozen = planner.target("FL", 0.86, **slow)
    np.testing.assert_allclose(frozen.position, planner.plan("FL", **slow).position)
    np.testing.assert_array_equal(planner.target("FL", 0.95, **fast).position, frozen.position)
    # the next swing plans afresh
    np.testing.assert_allclose(
        planner.target("FL", 0.1, **fast).position, planner.plan("FL", **fast).position
    )


def test_validation():
    with pytest.raises(ValueError, match="max_step must be > 0"):
        FootholdPlanner(HIPS, max_step=0.0)
    with pytest.raises(ValueError, match="k_v must be >= 0"):
        FootholdPlanner(HIPS, k_v=-0.1)
    with pytest.raises(ValueError, match=r"freeze_fraction must be in \[0, 1\)"):
        FootholdPlanner(HIPS, freeze_fraction=1.0)
    with pytest.raises(ValueError, match=r"hip_offsets\['FL'\] must have shape"):
        FootholdPlanner({"FL": (0.1,)})
    with pytest.raises(ValueError, match="hip_offsets must be a non-empty mapping"):
        FootholdPlanner({})
    planner = FootholdPlanner(HIPS)
    with pytest.raises(ValueError, match="base_yaw must be finite"):
        planner.plan("FL", **state(base_yaw=math.nan))
    with pytest.raises(ValueError, match="time_to_touchdown must be >= 0"):
        planner.plan("FL", **state(time_to_touchdown=-0.1))
    with pytest.raises(ValueError, match="leg must be one of"):
        planner.plan("XX", **state())
