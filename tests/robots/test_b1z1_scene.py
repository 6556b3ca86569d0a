import mujoco
import numpy as np
import pytest

from robots import b1z1
from robots.b1z1.stand import StandPD
from robots.scene import OBJECT_CATEGORIES, TERRAINS


@pytest.mark.parametrize("terrain", TERRAINS)
def test_robot_stands_10s_under_joint_pd_on_each_terrain(terrain):
    scene = b1z1.build_scene(terrain, table_height=0.3, object_category="cuboidal", seed=4)
    model, data = scene.model, scene.make_data()
    pd = StandPD(model)
    base = model.body(b1z1.constants.BASE_BODY).id
    min_z, max_tilt = np.inf, 0.0
    for _ in range(int(10.0 / model.opt.timestep)):
        pd(data)
        mujoco.mj_step(model, data)
        min_z = min(min_z, data.xpos[base, 2])
        max_tilt = max(max_tilt, np.degrees(np.arccos(data.xmat[base, 8])))
    assert min_z > 0.40, "the base sagged or fell"
    assert max_tilt < 10.0
    touch = np.array([data.sensor(n).data[0] for n in b1z1.constants.FOOT_TOUCH])
    assert np.all(touch > 50.0), "every foot carries load"
    assert touch.sum() == pytest.approx(model.body_subtreemass[base] * 9.81, rel=0.15)


@pytest.mark.parametrize("terrain", TERRAINS)
@pytest.mark.parametrize("category", OBJECT_CATEGORIES)
def test_full_scene_compiles_and_object_rests(terrain, category):
    for height in (0.0, 0.3, 0.6):
        scene = b1z1.build_scene(terrain, height, category, seed=11)
        model, data = scene.model, scene.make_data()
        pd = StandPD(model)
        obj = model.body("object").id
        start = data.xpos[obj].copy()
        for _ in range(int(1.0 / model.opt.timestep)):
            pd(data)
            mujoco.mj_step(model, data)
        assert np.linalg.norm(data.xpos[obj] - start) < 0.01, (terrain, category, height)
        assert data.xpos[obj, 2] > height - 0.01


def test_same_seed_same_scene():
    a = b1z1.build_scene("heightfield", 0.2, "convex", seed=5).model
    b = b1z1.build_scene("heightfield", 0.2, "convex", seed=5).model
    c = b1z1.build_scene("heightfield", 0.2, "convex", seed=6).model
    np.testing.assert_array_equal(a.hfield_data, b.hfield_data)
    np.testing.assert_array_equal(a.key_qpos, b.key_qpos)
    assert not np.array_equal(a.key_qpos, c.key_qpos)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"terrain": "lava"}, "terrain must be one of 'plane', 'heightfield', 'trimesh'"),
        ({"table_height": 0.7}, r"table_height must be in \[0.0, 0.6\]"),
        ({"table_height": float("nan")}, "table_height must be finite"),
        ({"object_category": "banana"}, "object_category must be one of 'spherical'"),
        ({"seed": -1}, "seed must be an integer"),
        ({"table_xy": (float("inf"), 0.0)}, "table_xy must be finite"),
    ],
)
def test_bad_scene_arguments_raise_before_building(kwargs, message):
    with pytest.raises(ValueError, match=message):
        b1z1.load_mujoco(**kwargs)


def test_stand_keyframe_puts_feet_on_ground():
    scene = b1z1.build_scene("plane", 0.0, None, seed=0)
    data = scene.make_data()
    for f in b1z1.FOOT_FRAMES:
        assert data.site(f).xpos[2] == pytest.approx(b1z1.constants.FOOT_RADIUS, abs=2e-3)
