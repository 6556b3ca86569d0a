import math

import numpy as np
import pytest

from wbc_qp.locomotion import BaseReference

DT = 0.002


def track(reference, steps, *, v_x, yaw_rate, v_y=0.0, dt=DT):
    """Update with a measured base that follows the desired pose exactly."""
    target = reference.target
    for _ in range(steps):
        target = reference.update(
            dt,
            v_x=v_x,
            v_y=v_y,
            yaw_rate=yaw_rate,
            measured_position=target.position,
            measured_yaw=target.yaw,
        )
    return target


def test_constant_command_follows_the_analytic_arc():
    reference = BaseReference()
    x0, y0, yaw0 = 1.0, -0.5, 0.3
    reference.reset(np.array([x0, y0, 0.5]), yaw0)
    v, w, steps = 0.4, 0.7, 1500
    target = track(reference, steps, v_x=v, yaw_rate=w)
    t = steps * DT
    radius = v / w
    expected = np.array(
        [
            x0 + radius * (math.sin(yaw0 + w * t) - math.sin(yaw0)),
            y0 - radius * (math.cos(yaw0 + w * t) - math.cos(yaw0)),
        ]
    )
    np.testing.assert_allclose(target.position, expected, atol=1e-9)
    assert target.yaw == pytest.approx(yaw0 + w * t)
    np.testing.assert_allclose(
        target.velocity, v * np.array([math.cos(target.yaw), math.sin(target.yaw)])
    )
    assert target.yaw_rate == w


def test_straight_line_without_yaw_rate():
    reference = BaseReference()
    reference.reset(np.zeros(2), math.pi / 2)
    target = track(reference, 500, v_x=0.5, v_y=0.2, yaw_rate=0.0)
    np.testing.assert_allclose(target.position, [-0.2, 0.5], atol=1e-12)  # 1 s along +y, -x


def test_desired_position_is_held_near_the_measured_base():
    reference = BaseReference(max_position_error=0.10)
    measured = np.array([2.0, 3.0])
    target = None
    for _ in range(1000):  # the base is stuck: the desired pose must not run away
        target = reference.update(
            DT, v_x=0.6, yaw_rate=0.0, measured_position=measured, measured_yaw=0.0
        )
        assert np.linalg.norm(target.position - measured) <= 0.10 + 1e-12
    assert np.linalg.norm(target.position - measured) == pytest.approx(0.10)
    np.testing.assert_allclose(target.position, measured + [0.10, 0.0], atol=1e-12)
    np.testing.assert_allclose(target.velocity, [0.6, 0.0])  # the feed-forward velocity stays


def test_yaw_error_clamp_is_optional():
    free = BaseReference()
    held = BaseReference(max_yaw_error=0.2)
    for reference in (free, held):
        for _ in range(500):
            reference.update(
                DT,
                v_x=0.0,
                yaw_rate=1.0,
                measured_position=np.zeros(2),
                measured_yaw=math.pi - 0.05,
            )
    assert free.target.yaw == pytest.approx(math.pi - 0.05 + 1.0)
    # 0.2 ahead of the measured yaw, across the +-pi wrap
    assert math.remainder(held.target.yaw - (math.pi - 0.05), 2 * math.pi) == pytest.approx(0.2)


def test_out_of_range_commands_are_clipped():
    reference = BaseReference()
    reference.reset(np.zeros(2), 0.0)
    target = reference.update(
        DT, v_x=3.0, v_y=-1.0, yaw_rate=-5.0, measured_position=np.zeros(2), measured_yaw=0.0
    )
    assert target.yaw_rate == -1.0
    assert np.linalg.norm(target.velocity) == pytest.approx(math.hypot(0.6, 0.3))
    assert reference.clip_command(-2.0, 2.0) == (-0.6, 0.0, 1.0)
    assert reference.clip_command(0.25, -0.5, 0.1) == (0.25, 0.1, -0.5)


@pytest.mark.parametrize("field", ["v_x", "v_y", "yaw_rate"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_command_raises_naming_the_field(field, bad):
    reference = BaseReference()
    command = {"v_x": 0.1, "v_y": 0.0, "yaw_rate": 0.2, field: bad}
    with pytest.raises(ValueError, match=rf"^{field} must be finite"):
        reference.update(DT, **command, measured_position=np.zeros(2), measured_yaw=0.0)
    assert reference.target is None  # nothing was integrated


def test_validation():
    with pytest.raises(ValueError, match="max_position_error must be > 0"):
        BaseReference(max_position_error=0.0)
    with pytest.raises(ValueError, match="max_yaw_error must be > 0"):
        BaseReference(max_yaw_error=-1.0)
    with pytest.raises(ValueError, match="v_x_range must have low <= high"):
        BaseReference(v_x_range=(0.6, -0.6))
    with pytest.raises(ValueError, match=r"yaw_rate_range\[1\] must be finite"):
        BaseReference(yaw_rate_range=(-1.0, math.nan))
    reference = BaseReference()
    with pytest.raises(ValueError, match="dt must be > 0"):
        reference.update(
            0.0, v_x=0.0, yaw_rate=0.0, measured_position=np.zeros(2), measured_yaw=0.0
        )
    with pytest.raises(ValueError, match="measured_position must be finite"):
        reference.update(
            DT, v_x=0.0, yaw_rate=0.0, measured_position=[np.nan, 0.0], measured_yaw=0.0
        )
    with pytest.raises(ValueError, match=r"measured_position must have shape \(2,\) or \(3,\)"):
        reference.update(DT, v_x=0.0, yaw_rate=0.0, measured_position=np.zeros(4), measured_yaw=0.0)


FEET = np.array([[0.4, 0.25, 0.02], [0.4, -0.25, 0.02], [-0.4, 0.25, 0.02], [-0.4, -0.25, 0.02]])


def test_anchor_keeps_the_base_where_it_stood_over_the_feet():
    reference = BaseReference()
    base, yaw = np.array([0.05, 0.01, 0.5]), 0.4
    reference.reset(base, yaw)
    reference.set_anchor(base, yaw, FEET)
    rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    np.testing.assert_allclose(rot @ reference.anchor_offset, [0.05, 0.01], atol=1e-12)
    # the measured base drifts forward (an arm reaching out): the reference stays over the feet
    for _ in range(200):
        reference.update(
            DT, v_x=0.0, yaw_rate=0.0, measured_position=base + [0.08, 0.0, 0.0], measured_yaw=yaw
        )
        xy = reference.anchor(FEET)
    np.testing.assert_allclose(xy, [0.05, 0.01], atol=1e-12)
    target = reference.target
    np.testing.assert_allclose(target.position, xy)
    assert target.yaw == yaw and target.yaw_rate == 0.0 and not target.velocity.any()
    # feet moved by d (a step): the anchor moves by d; (n, 2) feet do the same
    d = np.array([0.2, -0.1, 0.0])
    np.testing.assert_allclose(reference.anchor(FEET + d), xy + d[:2], atol=1e-12)
    np.testing.assert_allclose(reference.anchor((FEET + d)[:, :2]), xy + d[:2], atol=1e-12)


def test_take_over_continues_the_pose_and_the_anchor():
    a = BaseReference()
    a.reset(np.array([1.0, 2.0]), 0.5)
    a.set_anchor(np.array([1.0, 2.0]), 0.5, FEET + [1.0, 2.0, 0.0])
    track(a, 100, v_x=0.3, yaw_rate=0.2)
    b = BaseReference()
    b.take_over(a)
    np.testing.assert_array_equal(b.target.position, a.target.position)
    assert b.target.yaw == a.target.yaw
    np.testing.assert_array_equal(b.anchor_offset, a.anchor_offset)
    pa, pb = a.anchor(FEET), b.anchor(FEET)
    np.testing.assert_array_equal(pa, pb)


def test_anchor_arguments_are_checked():
    reference = BaseReference()
    with pytest.raises(ValueError, match="anchor needs a desired pose"):
        reference.anchor(FEET)
    reference.reset(np.zeros(2), 0.0)
    with pytest.raises(ValueError, match=r"feet must have shape \(n, 2\) or \(n, 3\)"):
        reference.anchor(np.zeros(3))
    with pytest.raises(ValueError, match="feet must be finite"):
        reference.anchor(np.full((4, 3), math.nan))
    with pytest.raises(ValueError, match="yaw must be finite"):
        reference.set_anchor(np.zeros(3), math.inf, FEET)
    with pytest.raises(ValueError, match="other must be a BaseReference with a desired pose"):
        reference.take_over(BaseReference())
