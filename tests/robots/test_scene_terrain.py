"""Tests of the terrains: geometry MuJoCo sees, height lookups, flat patches, conventions."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from robots.conventions import GROUP_WORLD, RAYCAST_GROUPS, WORLD_CONAFFINITY, WORLD_CONTYPE
from robots.scene import TERRAINS, add_terrain
from robots.scene.flat_patches import MIN_SINK

PATCHES = ((0.0, 0.0, 0.9), (1.0, 0.0, 0.8))
AMPLITUDE = 0.04


def _build(terrain: str, seed: int = 0, amplitude: float = AMPLITUDE, patches=PATCHES, **kw):
    spec = mujoco.MjSpec()
    info = add_terrain(spec, terrain, np.random.default_rng(seed), amplitude, 4.0, patches, **kw)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return info, model, data


def _ray_heights(model, data, xy: np.ndarray) -> np.ndarray:
    geomid = np.zeros(1, dtype=np.int32)
    out = []
    for x, y in xy:
        start = np.array([x, y, 1.0])
        dist = mujoco.mj_ray(
            model, data, start, np.array([0, 0, -1.0]), RAYCAST_GROUPS, 1, -1, geomid
        )
        assert dist >= 0, f"ray at {(x, y)} missed the terrain"
        out.append(1.0 - dist)
    return np.array(out)


def _random_xy(rng: np.random.Generator, n: int, half: float = 1.9) -> np.ndarray:
    return rng.uniform(-half, half, size=(n, 2))


@pytest.mark.parametrize("terrain", TERRAINS)
def test_height_at_matches_what_mujoco_ray_casts(terrain):
    info, model, data = _build(terrain)
    xy = _random_xy(np.random.default_rng(1), 300)
    expected = _ray_heights(model, data, xy)
    got = np.array([info.height_at(x, y) for x, y in xy])
    np.testing.assert_allclose(got, expected, atol=1e-6)
    # Vectorised calls agree with scalar ones.
    np.testing.assert_allclose(info.height_at(xy[:, 0], xy[:, 1]), got, atol=1e-12)


@pytest.mark.parametrize("terrain", ["heightfield", "trimesh"])
@pytest.mark.parametrize("seed", range(3))
def test_relief_has_the_requested_amplitude_around_zero(terrain, seed):
    info, _, _ = _build(terrain, seed)
    grid = np.linspace(-1.95, 1.95, 300)
    xx, yy = np.meshgrid(grid, grid)
    z = info.height_at(xx, yy)
    assert np.ptp(z) <= AMPLITUDE + 1e-9
    assert np.ptp(z) >= 0.5 * AMPLITUDE
    assert abs(np.mean(z)) < AMPLITUDE / 4


@pytest.mark.parametrize("terrain", TERRAINS)
def test_flat_patches_are_flat_at_zero(terrain):
    info, model, data = _build(terrain)
    rng = np.random.default_rng(2)
    for cx, cy, radius in PATCHES:
        r = radius * np.sqrt(rng.uniform(size=100))
        phi = rng.uniform(0, 2 * np.pi, size=100)
        xy = np.column_stack([cx + r * np.cos(phi), cy + r * np.sin(phi)])
        assert np.abs(info.height_at(xy[:, 0], xy[:, 1])).max() < 1e-8
        assert np.abs(_ray_heights(model, data, xy)).max() < 1e-6


@pytest.mark.parametrize("terrain", ["heightfield", "trimesh"])
def test_zero_amplitude_is_flat(terrain):
    info, model, data = _build(terrain, amplitude=0.0, patches=())
    xy = _random_xy(np.random.default_rng(3), 100)
    assert np.abs(_ray_heights(model, data, xy)).max() < 1e-6
    assert np.abs(info.height_at(xy[:, 0], xy[:, 1])).max() < 1e-9
    # With patches, only the ground next to a pad dips, by MIN_SINK at most.
    info, model, data = _build(terrain, amplitude=0.0)
    z = _ray_heights(model, data, xy)
    assert z.max() < 1e-6 and z.min() > -MIN_SINK - 1e-6
    assert np.any(z < -MIN_SINK / 2)


@pytest.mark.parametrize("terrain", ["heightfield", "trimesh"])
def test_pads_cover_the_patches_and_the_relief_is_sunk_under_them(terrain):
    info, model, _ = _build(terrain)
    assert len(info.pads) == 1  # the two patches are close: one merged pad
    xmin, xmax, ymin, ymax = info.pads[0]
    for cx, cy, r in PATCHES:
        assert xmin <= cx - r and cx + r <= xmax and ymin <= cy - r and cy + r <= ymax
    pad = model.geom("terrain_pad_0")
    assert pad.type[0] == mujoco.mjtGeom.mjGEOM_BOX
    assert pad.pos[2] + pad.size[2] == pytest.approx(0.0)
    xx, yy = np.meshgrid(np.linspace(xmin, xmax, 60), np.linspace(ymin, ymax, 60))
    assert np.all(info.surface.relief(xx, yy) <= -MIN_SINK + 1e-9)
    assert np.all(info.height_at(xx, yy) == 0.0)
    far = _build(terrain, patches=((-1.5, -1.5, 0.3), (1.5, 1.5, 0.3)))[0]
    assert len(far.pads) == 2


def test_trimesh_is_many_convex_tiles():
    info, model, _ = _build("trimesh")
    mesh_geoms = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    tiles = [name for name in info.geom_names if name.startswith("terrain_tile_")]
    assert len(mesh_geoms) == len(tiles) == 100
    for g in mesh_geoms:
        mesh = model.geom_dataid[g]
        adr, num = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        verts = model.mesh_vert[adr : adr + num]
        hull = ConvexHull(verts)
        # Every vertex is a hull vertex: the mesh is its own convex hull, so MuJoCo's
        # convex collision shape is exactly the tile.
        assert len(hull.vertices) == num == 8
        assert model.mesh_facenum[mesh] == len(hull.simplices)


def test_trimesh_has_steps_and_tilts():
    info, _, _ = _build("trimesh", seed=4, patches=())
    surface = info.surface.relief
    moving = np.abs(surface.gx) + np.abs(surface.gy) > 0
    assert moving.sum() >= 5  # tilted tiles
    level = ~moving & (np.abs(surface.h0) > 1e-6)
    assert level.sum() >= 5  # raised or sunk level tiles (steps)


@pytest.mark.parametrize("terrain", TERRAINS)
def test_world_geoms_follow_the_conventions(terrain):
    info, model, _ = _build(terrain, friction=0.7)
    assert model.ngeom == len(info.geom_names)
    for name in info.geom_names:
        geom = model.geom(name)
        assert geom.group[0] == GROUP_WORLD
        assert geom.contype[0] == WORLD_CONTYPE
        assert geom.conaffinity[0] == WORLD_CONAFFINITY
        assert geom.friction[0] == pytest.approx(0.7)
        assert geom.bodyid[0] == 0


@pytest.mark.parametrize("terrain", ["heightfield", "trimesh"])
def test_ball_lands_on_rough_terrain_at_height_at(terrain):
    """A small ball dropped off the patches settles where height_at says the ground is."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    info = add_terrain(spec, terrain, np.random.default_rng(5), AMPLITUDE, 4.0, PATCHES)
    xy = (-1.5, 1.5)
    ground = info.height_at(*xy)
    body = spec.worldbody.add_body(name="probe", pos=[xy[0], xy[1], ground + 0.05])
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], mass=0.1)
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(100):  # 0.2 s: falls 4 cm and touches down, before it can roll far
        mujoco.mj_step(model, data)
    z = data.body("probe").xpos[2]
    below = info.height_at(*data.body("probe").xpos[:2])
    assert z - 0.01 == pytest.approx(below, abs=0.003)


def test_same_seed_same_terrain():
    a, ma, _ = _build("heightfield", seed=7)
    b, mb, _ = _build("heightfield", seed=7)
    c, mc, _ = _build("heightfield", seed=8)
    np.testing.assert_array_equal(ma.hfield_data, mb.hfield_data)
    assert np.any(ma.hfield_data != mc.hfield_data)
    ta, _, _ = _build("trimesh", seed=7)
    tb, _, _ = _build("trimesh", seed=7)
    tc, _, _ = _build("trimesh", seed=8)
    np.testing.assert_array_equal(ta.surface.relief.h0, tb.surface.relief.h0)
    assert np.any(ta.surface.relief.h0 != tc.surface.relief.h0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"terrain": "sand"}, r"terrain must be one of 'plane', 'heightfield', 'trimesh'"),
        ({"rng": 3}, "rng"),
        ({"amplitude": -0.01}, "amplitude"),
        ({"amplitude": float("nan")}, "amplitude"),
        ({"size": 0.0}, "size"),
        ({"flat_patches": [(0.0, 0.0, -1.0)]}, "flat_patches"),
        ({"flat_patches": [(0.0, 0.0)]}, "flat_patches"),
        ({"friction": 0.0}, "friction"),
    ],
)
def test_bad_input_raises_before_building(kwargs, match):
    args = {
        "terrain": "heightfield",
        "rng": np.random.default_rng(0),
        "amplitude": 0.03,
        "size": 8.0,
        "flat_patches": (),
        "friction": 1.0,
    }
    args.update(kwargs)
    spec = mujoco.MjSpec()
    with pytest.raises(ValueError, match=match):
        add_terrain(spec, **args)
    assert len(spec.geoms) == 0 and len(spec.hfields) == 0 and len(spec.meshes) == 0


@pytest.mark.parametrize("terrain", ["heightfield", "trimesh"])
def test_padded_surface_equals_relief_off_the_pads_and_zero_on_them(terrain):
    """The scalar and all-on-pad fast paths give exactly the reference formula."""
    from robots.scene.flat_patches import distance_to_pads

    info, _, _ = _build(terrain)
    surface = info.surface
    rects = surface.rects
    rng = np.random.default_rng(2)
    corners = np.array([(r[i], r[j]) for r in rects for i in (0, 1) for j in (2, 3)])
    xy = np.concatenate([_random_xy(rng, 200), corners, corners + 1e-9, corners - 1e-9])
    x, y = xy[:, 0], xy[:, 1]
    reference = np.where(distance_to_pads(x, y, rects) <= 0.0, 0.0, surface.relief(x, y))
    scalar = np.array([surface(a, b) for a, b in xy])
    assert np.array_equal(scalar, reference)
    assert np.array_equal(surface(x, y), reference)
    inside = xy[distance_to_pads(x, y, rects) <= 0.0]
    assert len(inside) > 10
    assert np.array_equal(surface(inside[:, 0], inside[:, 1]), np.zeros(len(inside)))
