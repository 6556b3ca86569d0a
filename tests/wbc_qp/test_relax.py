"""An infeasible QP is re-solved with its state bounds relaxed, physics rows kept."""

import mujoco
import numpy as np
import pytest

from robots import b1z1
from robots.b1z1.wbc import B1Z1WholeBodyController

LEGS = ("FL", "FR", "RL", "RR")


def _controller(**config):
    model = b1z1.build_scene("plane", 0.0, None, seed=0).model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    mujoco.mj_forward(model, data)
    wbc = B1Z1WholeBodyController(model, **config)
    wbc.step(data)  # the robot model is updated at this state
    return wbc, data


def _extra_rows(ctrl):
    """Row slices of BaseBounds and SupportPolygon in the QP's C (after friction, tau)."""
    r0 = 5 * len(LEGS) + ctrl.robot.na
    k = 2 + len(ctrl.bounds.height_ids)
    return slice(r0, r0 + k), slice(r0 + k, r0 + k + len(LEGS))


def test_relax_levels_drop_only_the_state_bounds():
    wbc, _ = _controller()
    qp = wbc.controller.qp
    full, one, two = (qp.build(LEGS, relax=r) for r in (0, 1, 2))
    bounds, support = _extra_rows(wbc.controller)
    heights = np.arange(bounds.start, bounds.stop)[wbc.controller.bounds.relaxable_rows]
    pitch = bounds.start + 1
    assert np.isfinite(full.l[heights]).all()
    assert np.isneginf(one.l[heights]).all() and np.isposinf(one.u[heights]).all()
    # the pitch row, the support polygon, friction and torque rows are unchanged
    keep = np.r_[np.arange(bounds.start), pitch, np.arange(support.start, support.stop)]
    np.testing.assert_array_equal(one.l[keep], full.l[keep])
    np.testing.assert_array_equal(one.u[keep], full.u[keep])
    np.testing.assert_array_equal(one.A, full.A)
    np.testing.assert_array_equal(one.lb, full.lb)  # level 1 keeps the joint limits
    assert np.isfinite(full.lb[6 : wbc.controller.robot.nv]).all()
    assert np.isneginf(two.lb).all() and np.isposinf(two.ub).all()


@pytest.mark.parametrize("max_relax", [0, 2])
def test_infeasible_height_bound_is_relaxed_or_reported(max_relax):
    wbc, data = _controller(max_relax=max_relax)
    ctrl = wbc.controller
    # a base height bound 0.4 m above the base: needs an upward acceleration the
    # contact forces cannot give
    ctrl.bounds.height = (0.9, 1.2)
    out = wbc.step(data)
    if max_relax == 0:
        assert out.status == "qp_failed" and out.relaxed == 0
    else:
        assert out.status == "ok" and out.relaxed == 1
        assert np.isfinite(out.tau).all()
