"""GaitSwitch: the stand/walk rule, its state as a value, handovers; gaits as values."""

import dataclasses
import math

import numpy as np
import pytest

from wbc_qp.locomotion import Gait, GaitScheduler, GaitSwitch, GaitSwitchState

QUAD = ("FL", "FR", "RL", "RR")
DIAGONALS = (("FL", "RR"), ("FR", "RL"))
DT = 0.002


def make_switch(**kwargs) -> GaitSwitch:
    return GaitSwitch(Gait.stand(QUAD), Gait.trot(DIAGONALS, 0.5, 0.6), **kwargs)


def snapshot(switch: GaitSwitch) -> tuple:
    """Everything the schedule answers now, exactly."""
    s = switch.scheduler
    legs = tuple(
        (s.in_contact(leg), s.swing_phase(leg), s.stance_phase(leg), s.force_scale(leg))
        for leg in QUAD
    )
    return s.gait.name, s.pending, s.time, s.phase, switch.idle_time, legs


def trotting(period: float) -> GaitSwitch:
    """A switch whose trot has ``period`` [s], trotting."""
    switch = GaitSwitch(Gait.stand(QUAD), Gait.trot(DIAGONALS, period, 0.6))
    switch.update(0.3, 0.0, DT)
    return switch


def commands(n: int, seed: int) -> list[tuple[float, float]]:
    """Held segments of stand, walk and turn commands (some just around the threshold)."""
    rng = np.random.default_rng(seed)
    out: list[tuple[float, float]] = []
    while len(out) < n:
        kind = rng.integers(4)
        v = float(rng.uniform(-0.6, 0.6)) if kind in (1, 3) else float(rng.uniform(-0.02, 0.02))
        w = float(rng.uniform(-1.0, 1.0)) if kind in (2, 3) else 0.0
        out += [(v, w)] * int(rng.integers(100, 1000))
    return out[:n]


def test_starts_standing_and_trots_at_once_on_a_moving_command():
    switch = make_switch()
    assert switch.standing and switch.scheduler.gait == switch.stand
    switch.update(0.02, 0.0, DT)  # at the threshold: not moving
    assert switch.standing and switch.idle_time == pytest.approx(DT)
    switch.update(0.0, -0.021, DT)  # a yaw rate alone moves it
    assert switch.scheduler.gait is switch.walk and not switch.standing
    assert switch.idle_time == 0.0


def test_stands_only_after_the_idle_duration():
    switch = make_switch()
    for _ in range(100):
        switch.update(0.3, 0.0, DT)
    idle_ticks = 0
    while switch.scheduler.pending is None and switch.scheduler.gait is switch.walk:
        switch.update(0.0, 0.0, DT)
        idle_ticks += 1
        assert idle_ticks < 1000
    # requested on the first tick with more than 0.5 s idle
    assert switch.idle_time - DT <= switch.idle_duration < switch.idle_time
    assert idle_ticks == pytest.approx(0.5 / DT, abs=1)
    for _ in range(500):
        switch.update(0.0, 0.0, DT)
    assert switch.standing
    # a moving command while the stand is pending asks for the trot again
    switch.update(0.4, 0.0, DT)
    assert switch.scheduler.gait is switch.walk


def test_without_a_walk_gait_it_never_lifts_a_foot():
    switch = GaitSwitch(Gait.stand(QUAD))
    for _ in range(300):
        switch.update(0.5, 1.0, DT)
    assert switch.standing and switch.walk is None
    assert switch.scheduler.stance_legs() == QUAD


def test_restore_continues_tick_for_tick_on_another_switch():
    plan = commands(6000, seed=1)
    a = make_switch()
    for v, w in plan[:1234]:
        a.update(v, w, DT)
    state = a.state()
    b = make_switch()  # equal gaits, other objects
    assert b.scheduler.gait is not a.scheduler.gait
    b.restore(state)
    assert snapshot(b) == snapshot(a)
    seen = set()
    for v, w in plan[1234:]:
        a.update(v, w, DT)
        b.update(v, w, DT)
        assert snapshot(b) == snapshot(a)
        seen.add(a.scheduler.gait.name)
    assert seen == {"stand", "trot"}


def test_restore_rewinds_the_same_switch():
    plan = commands(1500, seed=2)
    switch = make_switch()
    for v, w in plan[:700]:
        switch.update(v, w, DT)
    state = switch.state()
    first = []
    for v, w in plan[700:]:
        switch.update(v, w, DT)
        first.append(snapshot(switch))
    switch.restore(state)
    again = []
    for v, w in plan[700:]:
        switch.update(v, w, DT)
        again.append(snapshot(switch))
    assert again == first


def test_take_over_copies_and_leaves_the_other_alone():
    a, b = make_switch(), make_switch()
    for _ in range(200):
        a.update(0.3, 0.2, DT)
    b.take_over(a)
    before = snapshot(a)
    for _ in range(100):
        b.update(0.0, 0.0, DT)
    assert snapshot(a) == before
    assert snapshot(b) != before


def test_state_is_a_frozen_value():
    switch = make_switch()
    switch.update(0.3, 0.0, DT)
    state = switch.state()
    with pytest.raises(dataclasses.FrozenInstanceError):
        state.idle_time = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        state.schedule.contact_start["FL"] = 0.0  # type: ignore[index]
    switch.update(0.3, 0.0, DT)
    assert state.schedule.time == pytest.approx(DT)  # later ticks leave it as it was


def test_scheduler_takes_gaits_not_names():
    stand, trot = Gait.stand(QUAD), Gait.trot(DIAGONALS)
    scheduler = GaitScheduler([stand, trot], stand)
    with pytest.raises(ValueError, match=r"gait must be one of .*\(a Gait, not a name\)"):
        scheduler.request_gait("trot")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="initial must be one of"):
        GaitScheduler([stand, trot], "stand")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="gait must be one of"):
        scheduler.request_gait(Gait.trot(DIAGONALS, period=0.4))  # same name, other gait
    scheduler.request_gait(Gait.trot(DIAGONALS))  # an equal value is the same gait
    assert scheduler.gait is trot and scheduler.gaits == (stand, trot)
    assert scheduler.gait_named("stand") is stand
    with pytest.raises(ValueError, match="name must be one of the gait names"):
        scheduler.gait_named("gallop")


def test_pending_is_a_gait():
    switch = make_switch()
    for _ in range(200):
        switch.update(0.3, 0.0, DT)
    while switch.scheduler.swing_legs() == ():
        switch.update(0.3, 0.0, DT)
    switch.scheduler.request_gait(switch.stand)
    assert switch.scheduler.pending is switch.stand and not switch.standing


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: GaitSwitch("stand"), "stand must be a Gait"),  # type: ignore[arg-type]
        (lambda: GaitSwitch(Gait.stand(QUAD), "trot"), "walk must be a Gait"),  # type: ignore[arg-type]
        (
            lambda: GaitSwitch(Gait.stand(QUAD), Gait.stand(QUAD)),
            "walk must have another name than stand's",
        ),
        (lambda: make_switch(moving_threshold=0.0), "moving_threshold must be > 0"),
        (lambda: make_switch(idle_duration=-1.0), "idle_duration must be >= 0"),
        (lambda: make_switch(ramp_duration=math.nan), "ramp_duration must be finite"),
        (lambda: make_switch().update(math.nan, 0.0, DT), "v_x must be finite"),
        (lambda: make_switch().update(0.0, math.inf, DT), "yaw_rate must be finite"),
        (lambda: make_switch().update(0.0, 0.0, 0.0), "dt must be > 0"),
        (lambda: make_switch().restore(make_switch()), "state must be a GaitSwitchState"),
        (lambda: make_switch().take_over(make_switch().state()), "other must be a GaitSwitch"),
        (
            lambda: make_switch().restore(GaitSwitchState(make_switch().state().schedule, -1.0)),
            "state.idle_time must be >= 0",
        ),
        (lambda: make_switch().take_over(trotting(period=0.4)), "state.gait must be one of"),
        (
            lambda: make_switch().take_over(make_switch(ramp_duration=0.1)),
            "state.ramp_duration must be this scheduler's 0.05",
        ),
        (
            lambda: make_switch().take_over(
                GaitSwitch(Gait.stand(("A", "B")), Gait.trot((("A",), ("B",))))
            ),
            "state.gait must be one of",
        ),
    ],
)
def test_bad_arguments_are_named(call, match):
    with pytest.raises(ValueError, match=match):
        call()
