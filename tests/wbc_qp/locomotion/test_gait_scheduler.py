import math

import numpy as np
import pytest

from wbc_qp.locomotion import Gait, GaitScheduler

QUAD = ("FL", "FR", "RL", "RR")
DIAGONALS = (("FL", "RR"), ("FR", "RL"))
DT = 0.001


def quad_scheduler(period=0.5, duty=0.6, ramp=0.05, initial="trot"):
    gaits = [
        Gait.stand(QUAD),
        Gait.trot(DIAGONALS, period, duty),
        Gait.walk(("RL", "FL", "RR", "FR")),
    ]
    start = next(gait for gait in gaits if gait.name == initial)
    return GaitScheduler(gaits, start, ramp_duration=ramp)


def run(scheduler, duration, dt=DT, on_tick=None):
    """Step and record contact and force scale per tick: dict leg -> arrays."""
    n = round(duration / dt)
    contact = {leg: np.zeros(n, bool) for leg in scheduler.legs}
    scale = {leg: np.zeros(n) for leg in scheduler.legs}
    for k in range(n):
        if on_tick is not None:
            on_tick(k, scheduler)
        scheduler.update(dt)
        for leg in scheduler.legs:
            contact[leg][k] = scheduler.in_contact(leg)
            scale[leg][k] = scheduler.force_scale(leg)
    return contact, scale


def test_gait_offsets_and_durations():
    trot = Gait.trot(DIAGONALS, period=0.5, duty=0.6)
    assert dict(trot.offsets) == {"FL": 0.0, "RR": 0.0, "FR": 0.5, "RL": 0.5}
    assert trot.stance_duration == pytest.approx(0.3)
    assert trot.swing_duration == pytest.approx(0.2)
    walk = Gait.walk(("RL", "FL", "RR", "FR"))
    assert [walk.offsets[leg] for leg in ("RL", "FL", "RR", "FR")] == [0.0, 0.25, 0.5, 0.75]
    assert Gait.stand(QUAD).duty == 1.0


def test_trot_diagonals_in_phase_and_pairs_opposite():
    scheduler = quad_scheduler()
    scheduler.update(0.5 * DT)  # no tick on a lift-off or touch-down instant
    contact, _ = run(scheduler, 2.0)
    np.testing.assert_array_equal(contact["FL"], contact["RR"])
    np.testing.assert_array_equal(contact["FR"], contact["RL"])
    assert not np.array_equal(contact["FL"], contact["FR"])
    # after the first cycle, FR is FL shifted by half a period
    half = round(0.25 / DT)
    steady = slice(round(0.6 / DT), round(1.9 / DT) - half)
    shifted = slice(steady.start + half, steady.stop + half)
    np.testing.assert_array_equal(contact["FL"][steady], contact["FR"][shifted])
    # the pairs never swing together (duty 0.6 > 0.5)
    assert not np.any(~contact["FL"] & ~contact["FR"])


@pytest.mark.parametrize("duty", [0.5, 0.6, 0.75, 0.9])
def test_duty_factor_is_the_fraction_of_time_in_contact(duty):
    period = 0.4
    scheduler = quad_scheduler(period=period, duty=duty)
    scheduler.update(0.5 * DT)
    contact, _ = run(scheduler, 3 * period)
    one_period = slice(round(period / DT), round(2 * period / DT))  # after the entry cycle
    for leg in QUAD:
        assert contact[leg][one_period].mean() == pytest.approx(duty, abs=2 * DT / period)


def test_swing_and_stance_phase_and_timing():
    scheduler = quad_scheduler()
    gait = scheduler.gait
    run(scheduler, 0.6)
    phases, stance_phases = [], []
    swing_started = False
    for _ in range(round(gait.period / DT)):
        scheduler.update(DT)
        if scheduler.in_contact("FL"):
            assert scheduler.swing_phase("FL") == 0.0
            assert scheduler.time_to_touchdown("FL") == 0.0
            assert scheduler.time_to_liftoff("FL") <= gait.stance_duration + 1e-9
            assert scheduler.stance_phase("FL") == pytest.approx(
                1 - scheduler.time_to_liftoff("FL") / gait.stance_duration
            )
            if not swing_started:
                stance_phases.append(scheduler.stance_phase("FL"))
        else:
            swing_started = True
            assert scheduler.time_to_liftoff("FL") == 0.0
            phase = scheduler.swing_phase("FL")
            assert phase == pytest.approx(
                1 - scheduler.time_to_touchdown("FL") / gait.swing_duration
            )
            phases.append(phase)
    assert len(phases) == round(gait.swing_duration / DT)
    assert np.all(np.diff(phases) > 0) and phases[0] < 0.01 and phases[-1] > 0.99
    assert np.all(np.diff(stance_phases) > 0) and stance_phases[-1] > 0.99


def test_force_scale_ramps_continuously_and_is_zero_in_swing():
    ramp = 0.05
    scheduler = quad_scheduler(ramp=ramp, initial="stand")
    scheduler.update(0.5 * DT)

    def switch(k, s):
        if k == 100:
            s.request_gait(s.gait_named("trot"))
        if k == 1737:
            s.request_gait(s.gait_named("stand"))

    contact, scale = run(scheduler, 2.5, on_tick=switch)
    assert scheduler.gait.name == "stand"
    for leg in QUAD:
        s, c = scale[leg], contact[leg]
        assert np.all((s >= 0) & (s <= 1))
        assert np.all(s[~c] == 0.0)
        # smoothstep slope is at most 1.5 / ramp
        assert np.max(np.abs(np.diff(s))) <= 1.5 * DT / ramp + 1e-9
        liftoffs = np.flatnonzero(c[:-1] & ~c[1:])
        touchdowns = np.flatnonzero(~c[:-1] & c[1:]) + 1
        assert len(liftoffs) >= 3 and len(touchdowns) >= 3
        tick = 3 * (DT / ramp) ** 2  # smoothstep one tick from its end
        assert np.all(s[liftoffs] <= tick)  # down to 0 at the last tick before lift-off
        assert np.all(s[touchdowns] <= tick)  # and up from 0 at touch-down
        assert np.all(s[liftoffs - round(ramp / DT) - 1] == 1.0)  # full before the ramp
    assert all(scale[leg][-1] == 1.0 for leg in QUAD)  # fully loaded again when standing


def test_zero_ramp_steps_the_force_limit():
    scheduler = quad_scheduler(ramp=0.0)
    contact, scale = run(scheduler, 1.0)
    for leg in QUAD:
        np.testing.assert_array_equal(scale[leg], contact[leg].astype(float))


def test_stand_keeps_every_leg_in_contact():
    scheduler = quad_scheduler(initial="stand")
    contact, scale = run(scheduler, 3.0)
    for leg in QUAD:
        assert contact[leg].all()
        assert np.all(scale[leg] == 1.0)
        assert math.isinf(scheduler.time_to_liftoff(leg))
        assert scheduler.stance_phase(leg) == 0.0
    assert scheduler.stance_legs() == QUAD and scheduler.swing_legs() == ()


def test_stand_to_trot_starts_after_one_ramp_with_all_feet_down():
    scheduler = quad_scheduler(initial="stand", ramp=0.05)
    scheduler.request_gait(scheduler.gait_named("trot"))
    assert scheduler.gait.name == "trot" and scheduler.pending is None
    assert scheduler.stance_legs() == QUAD
    assert min(scheduler.time_to_liftoff(leg) for leg in QUAD) == pytest.approx(0.05)
    assert all(scheduler.force_scale(leg) == 1.0 for leg in QUAD)


def test_switch_waits_for_all_feet_down_and_starts_no_new_swing():
    scheduler = quad_scheduler(period=0.5, duty=0.6, ramp=0.05)
    run(scheduler, 0.4)  # FL and RR in swing (they lift at 0.3 s)
    assert scheduler.swing_legs() == ("FL", "RR")
    scheduler.request_gait(scheduler.gait_named("stand"))
    assert scheduler.gait.name == "trot" and scheduler.pending == scheduler.gait_named("stand")
    assert scheduler.stance_legs() == ("FR", "RL")
    assert math.isinf(scheduler.time_to_liftoff("FR"))  # its lift-off is cancelled
    touchdown = scheduler.time_to_touchdown("FL")
    assert touchdown == pytest.approx(0.1)
    contact, _ = run(scheduler, touchdown + 0.5 * DT)  # up to the touch-down
    assert all(contact[leg].all() for leg in ("FR", "RL"))
    assert scheduler.gait.name == "stand" and scheduler.pending is None
    assert scheduler.stance_legs() == QUAD


def test_no_swing_begins_once_a_switch_is_pending():
    # a walk whose swings overlap: a stand request must hold down the legs due to lift off
    walk = Gait.walk(("RL", "FL", "RR", "FR"), period=1.0, duty=0.6)
    scheduler = GaitScheduler([Gait.stand(QUAD), walk], walk, ramp_duration=0.05)
    scheduler.update(0.5 * DT)
    run(scheduler, 1.3)
    wait = max(scheduler.time_to_touchdown(leg) for leg in scheduler.swing_legs())
    due = [leg for leg in scheduler.stance_legs() if 0.05 < scheduler.time_to_liftoff(leg) < wait]
    assert due  # some leg would lift off before the last swing lands
    scheduler.request_gait(scheduler.gait_named("stand"))
    contact, _ = run(scheduler, wait + 2 * DT)
    assert scheduler.gait.name == "stand"
    for leg in due:
        assert contact[leg].all()
    for leg in QUAD:  # nothing lifts off after the request (none was within the ramp)
        assert not np.any(contact[leg][:-1] & ~contact[leg][1:])


def test_walk_has_at_most_one_foot_in_the_air():
    scheduler = quad_scheduler(initial="walk")
    contact, _ = run(scheduler, 3.0)
    airborne = sum((~contact[leg]).astype(int) for leg in QUAD)
    assert airborne.max() == 1
    first_liftoff = {leg: np.argmin(contact[leg]) for leg in QUAD}
    order = sorted(QUAD, key=first_liftoff.get)
    assert order in (
        ["RL", "FL", "RR", "FR"],
        ["FL", "RR", "FR", "RL"],
        ["RR", "FR", "RL", "FL"],
        ["FR", "RL", "FL", "RR"],
    )


@pytest.mark.parametrize(
    "groups",
    [(("L",), ("R",)), (("L1", "R2", "L3"), ("R1", "L2", "R3"))],
    ids=["biped", "hexapod-tripod"],
)
def test_two_and_six_legs(groups):
    legs = tuple(leg for group in groups for leg in group)
    duty, period = 0.6, 0.8
    stand = Gait.stand(legs)
    scheduler = GaitScheduler([stand, Gait.trot(groups, period=period, duty=duty)], stand)
    scheduler.request_gait(scheduler.gait_named("trot"))
    contact, scale = run(scheduler, 3 * period)
    for group in groups:
        for leg in group:
            np.testing.assert_array_equal(contact[leg], contact[group[0]])
    a, b = contact[groups[0][0]], contact[groups[1][0]]
    assert not np.any(~a & ~b)
    steady = slice(round(period / DT), round(2 * period / DT))
    for leg in legs:
        assert contact[leg][steady].mean() == pytest.approx(duty, abs=2 * DT / period)
        assert np.all(scale[leg][~contact[leg]] == 0.0)


def test_requesting_the_running_gait_does_nothing():
    scheduler = quad_scheduler()
    run(scheduler, 0.37)
    phase = scheduler.phase
    scheduler.request_gait(scheduler.gait_named("trot"))
    assert scheduler.pending is None and scheduler.phase == phase


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Gait("trot", 0.0, 0.6, {"A": 0.0}), "period must be > 0"),
        (lambda: Gait("trot", math.nan, 0.6, {"A": 0.0}), "period must be finite"),
        (lambda: Gait("trot", 0.5, 0.0, {"A": 0.0}), r"duty must be in \(0, 1\]"),
        (lambda: Gait("trot", 0.5, 1.2, {"A": 0.0}), r"duty must be in \(0, 1\]"),
        (lambda: Gait("trot", 0.5, 0.6, {"A": 1.0}), r"offsets\['A'\] must be in \[0, 1\)"),
        (lambda: Gait("trot", 0.5, 0.6, {}), "offsets must be a non-empty mapping"),
        (lambda: Gait("", 0.5, 0.6, {"A": 0.0}), "name must be a non-empty string"),
        (lambda: Gait.trot((("A",), ("B",), ("C",))), "pairs must hold exactly two groups"),
        (lambda: Gait.from_groups("x", (("A",), ("A",)), 1.0, 0.5), "leg 'A' appears twice"),
    ],
)
def test_gait_validation(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_scheduler_validation():
    stand, trot = Gait.stand(QUAD), Gait.trot(DIAGONALS)
    with pytest.raises(ValueError, match="gaits must be a non-empty sequence"):
        GaitScheduler([], stand)
    with pytest.raises(ValueError, match="initial must be one of the scheduler's gaits"):
        GaitScheduler([stand, trot], Gait.walk(QUAD))
    with pytest.raises(ValueError, match="'stand' appears twice"):
        GaitScheduler([stand, stand], stand)
    with pytest.raises(ValueError, match="gaits must share one set of legs"):
        GaitScheduler([stand, Gait.trot((("L",), ("R",)))], stand)
    with pytest.raises(ValueError, match="ramp_duration must be >= 0"):
        GaitScheduler([stand, trot], stand, ramp_duration=-0.1)
    scheduler = GaitScheduler([stand, trot], stand)
    with pytest.raises(ValueError, match="dt must be > 0"):
        scheduler.update(0.0)
    with pytest.raises(ValueError, match="gait must be one of the scheduler's gaits"):
        scheduler.request_gait(Gait.walk(QUAD))
    with pytest.raises(ValueError, match="leg must be one of"):
        scheduler.in_contact("XX")
