"""The qp+rl backend: the QP with the learned policy as fallback, and its handovers."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hlc.lowlevel import LowLevelCommand, make_lowlevel
from hlc.lowlevel.qp_rl import HANDOVER_FORCE_STEP, MIN_RL_TIME


@pytest.fixture
def walking():
    ll = make_lowlevel("qp+rl")
    scene = ll.build_scene("plane", 0.0, None, 0)
    data = mujoco.MjData(scene.model)
    ll.bind(scene)
    ll.reset(data, (0.0, 0.0, 0.0))
    return ll, data


def _run(ll, data, seconds: float, cmd: LowLevelCommand) -> str:
    modes = ""
    for _ in range(round(seconds / 0.1)):
        st = ll.step(data, cmd, 0.1)
        assert st.status != "fallen"
        modes += ll.mode[0]
    return modes


def test_qp_mode_walks_without_switching(walking):
    ll, data = walking
    modes = _run(ll, data, 3.0, LowLevelCommand(v_x=0.3))
    assert set(modes) == {"q"} and ll.handover_log == []
    assert ll.base_velocity(data)[0][0] == pytest.approx(0.3, abs=0.1)


def test_injected_failure_switches_to_rl_and_back_smoothly(walking):
    ll, data = walking
    cmd = LowLevelCommand(v_x=0.3)
    _run(ll, data, 1.0, cmd)
    ll.inject_qp_failure(0.5)
    st = ll.step(data, cmd, 0.1)
    assert st.status == "qp_failed" and st.info["switches"] == 1 and ll.mode == "rl"
    modes = _run(ll, data, 3.0, cmd)
    assert "q" in modes  # back on the QP once it is safe
    first_qp = modes.index("q")
    assert (first_qp + 1) * 0.1 >= MIN_RL_TIME
    to, reasons = [h["to"] for h in ll.handover_log], [h["reason"] for h in ll.handover_log]
    assert to == ["rl", "qp"] and reasons == ["qp_failed", "safe"]
    for h in ll.handover_log:
        assert 0.0 < h["max_dforce"] < HANDOVER_FORCE_STEP, h
    assert ll.base_velocity(data)[0][0] == pytest.approx(0.3, abs=0.15)
    assert not ll.fallen(data)


def test_ee_target_is_handed_over(walking):
    ll, data = walking
    _run(ll, data, 0.5, LowLevelCommand(ee_delta=[0.0, 0.0, 0.02, 0, 0, 0]))
    before = ll.ee_target()[0]
    ll.inject_qp_failure(0.2)
    ll.step(data, LowLevelCommand(), 0.1)
    assert ll.mode == "rl"
    np.testing.assert_allclose(ll.ee_target()[0], before, atol=0.02)


def test_inject_rejects_bad_duration(walking):
    ll, _ = walking
    with pytest.raises(ValueError, match="duration must be finite"):
        ll.inject_qp_failure(-1.0)


@pytest.mark.parametrize("slip_rule", [False, True])
def test_slip_rule_hands_over_only_when_enabled(slip_rule):
    """A whole robot sliding at 0.6 m/s (every stance foot): 'slip' after SLIP_STEPS steps."""
    from hlc.lowlevel.qp_rl import RULE_GRACE, SLIP_SPEED, SLIP_STEPS

    ll = make_lowlevel("qp+rl", slip_rule=slip_rule)
    scene = ll.build_scene("plane", 0.0, None, 0)
    data = mujoco.MjData(scene.model)
    ll.bind(scene)
    ll.reset(data, (0.0, 0.0, 0.0))
    data.qvel[:] = 0.0
    data.qvel[0] = 2 * SLIP_SPEED  # the free joint's world-frame linear velocity
    mujoco.mj_forward(scene.model, data)
    ll._t = RULE_GRACE + 0.1
    rules = [ll._rule(data, ll.qp.gait) for _ in range(SLIP_STEPS)]
    assert rules[:-1] == [""] * (SLIP_STEPS - 1)
    assert rules[-1] == ("slip" if slip_rule else "")


def test_slip_rule_must_be_a_bool():
    with pytest.raises(ValueError, match="slip_rule"):
        make_lowlevel("qp+rl", slip_rule="yes")


def test_deep_relaxation_hands_over_only_when_it_persists(walking, monkeypatch):
    """Relaxed (joint limits dropped) ticks: a run shorter than RELAX_TICKS stays on the QP."""
    import dataclasses

    from hlc.lowlevel.qp_rl import RELAX_SWITCH, RELAX_TICKS

    ll, data = walking
    cmd = LowLevelCommand()
    _run(ll, data, 0.5, cmd)
    relaxed_for = [0]
    compute = ll.qp.compute

    def relaxing(q, v):
        out = compute(q, v)
        if relaxed_for[0] > 0:
            relaxed_for[0] -= 1
            return dataclasses.replace(out, relaxed=RELAX_SWITCH)
        return out

    monkeypatch.setattr(ll.qp, "compute", relaxing)
    relaxed_for[0] = RELAX_TICKS - 1  # then a good tick: the count starts over
    assert _run(ll, data, 0.1, cmd) == "q" and ll.handover_log == []
    relaxed_for[0] = RELAX_TICKS - 1
    assert _run(ll, data, 0.1, cmd) == "q" and ll.handover_log == []
    relaxed_for[0] = RELAX_TICKS
    st = ll.step(data, cmd, 0.1)
    assert ll.mode == "rl" and st.info["switches"] == 1
    assert [h["reason"] for h in ll.handover_log] == ["qp_relaxed"]
