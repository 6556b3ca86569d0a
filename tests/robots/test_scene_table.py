"""Tests of the table builder."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robots.conventions import GROUP_WORLD, WORLD_CONAFFINITY, WORLD_CONTYPE
from robots.scene import add_table


@pytest.mark.parametrize("height", [0.02, 0.3, 0.6])
def test_table_top_is_at_the_requested_height(height):
    spec = mujoco.MjSpec()
    info = add_table(spec, height, (1.0, -0.5), top_size=(0.4, 0.5), friction=0.8)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert info.present and info.body_name == "table"
    assert info.top_z == pytest.approx(height)
    assert info.center == (1.0, -0.5)
    assert info.half_extents == pytest.approx((0.2, 0.25))
    assert model.body("table").jntnum[0] == 0  # static
    # A ray straight down onto the top's centre hits it at top_z; next to it, nothing.
    geomid = np.zeros(1, dtype=np.int32)
    down = np.array([0, 0, -1.0])
    dist = mujoco.mj_ray(model, data, np.array([1.0, -0.5, 2.0]), down, None, 1, -1, geomid)
    assert 2.0 - dist == pytest.approx(height)
    assert geomid[0] == model.geom("table_top").id
    dist = mujoco.mj_ray(model, data, np.array([1.25, -0.5, 2.0]), down, None, 1, -1, geomid)
    assert dist < 0
    # The pedestal reaches below the ground so rough terrain never shows a gap.
    low = min(
        data.geom_xpos[g][2] - model.geom_size[g][2]
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == model.body("table").id
    )
    assert low < 0.0
    for name in info.geom_names:
        geom = model.geom(name)
        assert geom.group[0] == GROUP_WORLD
        assert geom.contype[0] == WORLD_CONTYPE and geom.conaffinity[0] == WORLD_CONAFFINITY
        assert geom.friction[0] == pytest.approx(0.8)


def test_zero_height_builds_nothing_and_reports_the_ground():
    spec = mujoco.MjSpec()
    info = add_table(spec, 0.0, (1.0, 0.0), ground_z=0.01)
    assert not info.present and info.body_name is None
    assert info.top_z == pytest.approx(0.01)
    assert len(spec.bodies) == 1 and len(spec.geoms) == 0


def test_rng_jitters_the_top_reproducibly():
    a = add_table(mujoco.MjSpec(), 0.3, (1.0, 0.0), rng=np.random.default_rng(0))
    b = add_table(mujoco.MjSpec(), 0.3, (1.0, 0.0), rng=np.random.default_rng(0))
    c = add_table(mujoco.MjSpec(), 0.3, (1.0, 0.0))
    assert a.half_extents == b.half_extents
    assert a.half_extents != c.half_extents
    assert np.allclose(a.half_extents, c.half_extents, rtol=0.1)


@pytest.mark.parametrize("height", [-0.01, 0.61, 1.0, float("nan"), "high"])
def test_bad_height_names_table_height(height):
    spec = mujoco.MjSpec()
    with pytest.raises(ValueError, match=r"table_height must be in \[0.0, 0.6\]|table_height"):
        add_table(spec, height, (1.0, 0.0))
    assert len(spec.bodies) == 1 and len(spec.geoms) == 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"center_xy": (1.0, 0.0, 0.0)}, "center_xy"),
        ({"top_size": (0.0, 0.5)}, "top_size"),
        ({"friction": -1.0}, "friction"),
        ({"rng": "seed"}, "rng"),
    ],
)
def test_bad_arguments_raise(kwargs, match):
    args = {"height": 0.3, "center_xy": (1.0, 0.0)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        add_table(mujoco.MjSpec(), **args)
