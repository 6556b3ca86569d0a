"""Tests of add_scene and spawn_object: every terrain x object category x table height."""

from __future__ import annotations

import itertools

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robots.scene import (
    OBJECT_CATEGORIES,
    TERRAINS,
    add_scene,
    add_table,
    add_terrain,
    make_object,
    spawn_object,
)

TABLE_HEIGHTS = (0.0, 0.3, 0.6)
TIMESTEP = 0.002
CASES = list(itertools.product(TERRAINS, OBJECT_CATEGORIES, TABLE_HEIGHTS))


def _seed(terrain: str, category: str, height: float) -> int:
    return CASES.index((terrain, category, height))


def _lowest_point(info, xpos: np.ndarray, xquat: np.ndarray) -> float:
    rot = Rotation.from_quat(xquat, scalar_first=True)
    return float(xpos[2] - info.object.support(rot.inv().apply([0.0, 0.0, -1.0])))


@pytest.mark.parametrize(("terrain", "category", "height"), CASES)
def test_object_rests_where_it_was_spawned(terrain, category, height):
    spec = mujoco.MjSpec()
    spec.option.timestep = TIMESTEP
    rng = np.random.default_rng(_seed(terrain, category, height))
    info = add_scene(spec, terrain, height, category, rng)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    body = model.body(info.object_body)
    place = info.placement
    np.testing.assert_allclose(data.xpos[body.id], place.pos, atol=1e-12)

    # Spawned just above the support and clear of everything.
    top = info.table.top_z
    assert top == pytest.approx(height)
    lowest = _lowest_point(info, data.xpos[body.id], data.xquat[body.id])
    assert 0.001 <= lowest - top <= 0.002
    if info.table.present:
        for name in info.object_geoms:
            gap = mujoco.mj_geomDistance(
                model, data, model.geom(name).id, model.geom("table_top").id, 0.1, None
            )
            assert gap >= 0.001
    half = np.asarray(info.table.half_extents) - 0.08
    assert np.all(np.abs(np.asarray(place.pos[:2]) - info.table.center) <= half + 1e-12)

    q0 = data.xquat[body.id].copy()
    for _ in range(round(1.0 / TIMESTEP)):
        mujoco.mj_step(model, data)
    pos = data.xpos[body.id]
    drift = np.linalg.norm(pos - place.pos)
    turned = (
        Rotation.from_quat(data.xquat[body.id], scalar_first=True)
        * Rotation.from_quat(q0, scalar_first=True).inv()
    ).magnitude()
    lin, ang = np.linalg.norm(data.qvel[-6:-3]), np.linalg.norm(data.qvel[-3:])
    lowest = _lowest_point(info, pos, data.xquat[body.id])
    assert drift < 0.01, f"drifted {drift:.4f} m"
    assert turned < np.deg2rad(3.0), f"turned {np.rad2deg(turned):.2f} deg"
    assert lin < 0.005, f"still moving at {lin:.4f} m/s"
    assert ang < 0.1, f"still turning at {ang:.4f} rad/s"
    assert lowest > top - 0.002, "sank into its support"
    assert lowest < top + 0.0005, "not resting on its support"
    assert data.ncon >= 1


def _model_signature(model: mujoco.MjModel) -> list[np.ndarray]:
    return [
        model.geom_pos,
        model.geom_quat,
        model.geom_size,
        model.geom_friction,
        model.body_pos,
        model.body_quat,
        model.body_mass,
        model.hfield_data,
        model.mesh_vert,
        model.qpos0,
    ]


@pytest.mark.parametrize("terrain", TERRAINS)
def test_same_seed_same_scene(terrain):
    def build(seed):
        spec = mujoco.MjSpec()
        add_scene(spec, terrain, 0.3, "others", np.random.default_rng(seed))
        return spec.to_xml(), _model_signature(spec.compile())

    xml_a, sig_a = build(11)
    xml_b, sig_b = build(11)
    xml_c, sig_c = build(12)
    assert xml_a == xml_b
    for a, b in zip(sig_a, sig_b, strict=True):
        np.testing.assert_array_equal(a, b)
    assert xml_a != xml_c


def test_scene_info_names_exist_in_the_model():
    spec = mujoco.MjSpec()
    info = add_scene(spec, "trimesh", 0.3, "concave", np.random.default_rng(0))
    model = spec.compile()
    assert model.body(info.object_body).jntnum[0] == 1
    for name in info.object_geoms:
        assert model.geom(name).bodyid[0] == model.body(info.object_body).id
    for name in info.terrain.geom_names + info.table.geom_names:
        assert model.geom(name).bodyid[0] in (0, model.body("table").id)
    assert model.nlight == 1


def test_no_object_category_builds_no_object():
    spec = mujoco.MjSpec()
    info = add_scene(spec, "heightfield", 0.3, None, np.random.default_rng(0))
    model = spec.compile()
    assert info.object is None and info.placement is None and info.object_body is None
    assert info.object_geoms == ()
    assert model.njnt == 0 and model.body("table").id > 0


def test_spawn_on_the_ground_uses_the_terrain_height():
    spec = mujoco.MjSpec()
    rng = np.random.default_rng(3)
    terrain = add_terrain(spec, "trimesh", rng, 0.04, 4.0, flat_patches=())
    table = add_table(spec, 0.0, (1.0, 0.0))
    shape = make_object("cuboidal", rng)
    place = spawn_object(spec, shape, table, terrain, rng)
    x, y = place.pos[:2]
    assert place.support_z >= terrain.height_at(x, y) - 1e-12
    assert place.lowest_z == pytest.approx(place.support_z + 0.0015)


def test_spawn_keeps_the_margin_and_falls_back_to_the_centre():
    rng = np.random.default_rng(4)
    shape = make_object("cuboidal", rng)
    for margin in (0.0, 0.08, 0.2):
        spec = mujoco.MjSpec()
        terrain = add_terrain(spec, "plane", rng)
        table = add_table(spec, 0.3, (1.0, 0.0), top_size=(0.5, 0.6))
        place = spawn_object(spec, shape, table, terrain, rng, margin=margin)
        offset = np.abs(np.asarray(place.pos[:2]) - table.center)
        limit = np.maximum(np.asarray(table.half_extents) - margin, 0.0)
        assert np.all(offset <= limit + 1e-12)
    with pytest.raises(ValueError, match="margin"):
        spawn_object(mujoco.MjSpec(), shape, table, terrain, rng, margin=-0.1)
    with pytest.raises(ValueError, match="shape"):
        spawn_object(mujoco.MjSpec(), "box", table, terrain, rng)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"terrain": "lava"}, r"terrain must be one of 'plane', 'heightfield', 'trimesh'"),
        ({"table_height": 0.7}, r"table_height must be in \[0.0, 0.6\]"),
        ({"table_height": -0.1}, "table_height"),
        ({"object_category": "chair"}, r"object_category must be one of 'spherical'"),
        ({"rng": 0}, "rng"),
        ({"table_xy": (1.0,)}, "table_xy"),
        ({"robot_xy": (0.0, float("nan"))}, "robot_xy"),
        ({"terrain_amplitude": -0.01}, "terrain_amplitude"),
        ({"terrain_amplitude": 0.5}, "terrain_amplitude"),
    ],
)
def test_add_scene_validates_before_building(kwargs, match):
    args = {
        "terrain": "heightfield",
        "table_height": 0.3,
        "object_category": "convex",
        "rng": np.random.default_rng(0),
    }
    args.update(kwargs)
    spec = mujoco.MjSpec()
    with pytest.raises(ValueError, match=match):
        add_scene(spec, **args)
    assert len(spec.bodies) == 1 and len(spec.geoms) == 0
    assert len(spec.hfields) == 0 and len(spec.meshes) == 0 and len(spec.lights) == 0
