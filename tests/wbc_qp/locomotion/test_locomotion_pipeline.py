"""Gait, base reference, footholds and swings together, on a base that tracks perfectly."""

import math

import numpy as np

from wbc_qp.locomotion import (
    BaseReference,
    FootholdPlanner,
    Gait,
    GaitScheduler,
    SwingTrajectory,
)

HIPS = {"FL": (0.35, 0.12), "FR": (0.35, -0.12), "RL": (-0.35, 0.12), "RR": (-0.35, -0.12)}
DT = 0.002


def rot(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def walk_the_base(v_x, yaw_rate, duration=3.0):
    legs = tuple(HIPS)
    stand = Gait.stand(legs)
    trot = Gait.trot((("FL", "RR"), ("FR", "RL")), period=0.5, duty=0.6)
    gaits = GaitScheduler([stand, trot], stand)
    reference = BaseReference()
    reference.reset(np.zeros(2), 0.0)
    planner = FootholdPlanner(HIPS, k_v=0.1, max_step=0.3, foot_height=0.02)
    feet = {leg: np.append(HIPS[leg], 0.02) for leg in legs}
    swings: dict[str, SwingTrajectory] = {}
    base = reference.target
    gaits.request_gait(trot)
    log = {"jump": 0.0, "landing_jump": 0.0, "mid_stance_offsets": [], "touchdown_steps": []}
    was_in_contact = dict.fromkeys(legs, True)
    for k in range(round(duration / DT)):
        gaits.update(DT)
        base = reference.update(
            DT,
            v_x=v_x,
            yaw_rate=yaw_rate,
            measured_position=base.position,
            measured_yaw=base.yaw,
        )
        velocity = base.velocity
        for leg in legs:
            previous = feet[leg].copy()
            hip = base.position + rot(base.yaw) @ np.array(HIPS[leg])
            contact = gaits.in_contact(leg)
            if not contact:
                phase = gaits.swing_phase(leg)
                foothold = planner.target(
                    leg,
                    phase,
                    base_position=base.position,
                    base_yaw=base.yaw,
                    base_velocity=velocity,
                    command_velocity=(v_x, 0.0),
                    command_yaw_rate=yaw_rate,
                    time_to_touchdown=gaits.time_to_touchdown(leg),
                    stance_duration=gaits.gait.stance_duration,
                )
                if was_in_contact[leg]:
                    swings[leg] = SwingTrajectory(
                        feet[leg], foothold.position, gaits.gait.swing_duration
                    )
                swings[leg].retarget(foothold.position, phase)
                feet[leg] = swings[leg].evaluate(phase).position
            elif not was_in_contact[leg]:
                feet[leg] = swings[leg].target  # touch-down
                log["landing_jump"] = max(log["landing_jump"], np.linalg.norm(feet[leg] - previous))
                log["touchdown_steps"].append(np.linalg.norm(feet[leg][:2] - hip))
            elif k * DT > 1.0 and abs(gaits.stance_phase(leg) - 0.5) < 0.5 * DT / 0.3:
                log["mid_stance_offsets"].append(np.linalg.norm(feet[leg][:2] - hip))
            log["jump"] = max(log["jump"], float(np.linalg.norm(feet[leg] - previous)))
            was_in_contact[leg] = contact
    return log


def test_trot_forward_keeps_feet_continuous_and_under_the_hips_at_mid_stance():
    log = walk_the_base(v_x=0.5, yaw_rate=0.0)
    assert log["jump"] < 4.0 * DT  # no foot faster than 4 m/s (peak ~3 m/s here)
    assert log["landing_jump"] < 1e-4  # the swing ends on its target
    assert len(log["mid_stance_offsets"]) > 10
    # Raibert: the hip passes over the foot at mid-stance (exactly, with perfect tracking)
    assert max(log["mid_stance_offsets"]) < 1e-6
    # landing v T_st / 2 = 7.5 cm ahead of the hip (within the hip's travel in one tick:
    # touch-downs fall on tick instants, so rounding may detect one a tick late)
    np.testing.assert_allclose(log["touchdown_steps"], 0.5 * 0.3 / 2, atol=0.5 * DT + 1e-9)


def test_trot_while_turning_stays_within_reach():
    log = walk_the_base(v_x=0.6, yaw_rate=-1.0)
    assert log["jump"] < 6.0 * DT
    assert log["landing_jump"] < 1e-4
    assert 0.1 < max(log["touchdown_steps"]) <= 0.3
    assert max(log["mid_stance_offsets"]) < 1e-6
