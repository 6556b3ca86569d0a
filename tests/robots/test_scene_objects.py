"""Tests of the procedural objects: shapes, surface sampling, SDF, rest poses, MuJoCo bodies."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from robots.conventions import GROUP_OBJECT, WORLD_CONAFFINITY, WORLD_CONTYPE
from robots.scene import OBJECT_CATEGORIES, ObjectShape, ShapePiece, make_object
from robots.scene.objects import MASS_RANGE
from robots.scene.objects.concave import make_bowl, make_cup, make_u_channel
from robots.scene.objects.primitive_geometry import hull_sdf

SEEDS = range(12)


def _inside_hull(hull: ConvexHull, points: np.ndarray) -> np.ndarray:
    return np.all(points @ hull.equations[:, :3].T + hull.equations[:, 3] <= -1e-9, axis=1)


def _probe_inside_sample_hull(shape: ObjectShape, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Surface samples and random points inside their convex hull."""
    rng = np.random.default_rng(seed)
    pts = shape.sample_surface(1500, rng)
    hull = ConvexHull(pts)
    probe = rng.uniform(pts.min(axis=0), pts.max(axis=0), size=(6000, 3))
    return pts, probe[_inside_hull(hull, probe)]


# --- primitives and pieces ------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kind", "size", "point", "expected"),
    [
        ("sphere", [0.02], [0.05, 0.0, 0.0], 0.03),
        ("box", [0.01, 0.02, 0.03], [0.0, 0.0, 0.0], -0.01),
        ("box", [0.01, 0.02, 0.03], [0.04, 0.06, 0.03], 0.05),
        ("cylinder", [0.02, 0.03], [0.0, 0.0, 0.05], 0.02),
        ("cylinder", [0.02, 0.03], [0.05, 0.0, 0.0], 0.03),
        ("capsule", [0.01, 0.03], [0.0, 0.0, 0.06], 0.02),
        ("ellipsoid", [0.03, 0.02, 0.01], [0.0, 0.0, 0.01], 0.0),
    ],
)
def test_piece_sdf_known_values(kind, size, point, expected):
    piece = ShapePiece(kind, size)
    assert piece.sdf(np.array([point]))[0] == pytest.approx(expected, abs=1e-12)


def test_piece_pose_moves_the_sdf():
    quat = Rotation.from_euler("z", 90, degrees=True).as_quat(scalar_first=True)
    piece = ShapePiece("box", [0.05, 0.01, 0.01], pos=[1.0, 0.0, 0.0], quat=quat)
    # The long axis now points along y around x = 1.
    assert piece.sdf(np.array([[1.0, 0.05, 0.0]]))[0] == pytest.approx(0.0, abs=1e-12)
    assert piece.sdf(np.array([[1.05, 0.0, 0.0]]))[0] == pytest.approx(0.04, abs=1e-12)


def test_hull_sdf_matches_box_sdf():
    rng = np.random.default_rng(0)
    size = np.array([0.02, 0.03, 0.01])
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * size
    mesh = ShapePiece("mesh", [], vertices=corners)
    box = ShapePiece("box", size)
    pts = rng.uniform(-0.06, 0.06, size=(3000, 3))
    np.testing.assert_allclose(mesh.sdf(pts), box.sdf(pts), atol=1e-12)
    assert mesh.volume == pytest.approx(box.volume)
    assert mesh.area == pytest.approx(box.area)
    np.testing.assert_allclose(hull_sdf(mesh.hull, np.zeros((1, 3))), [-0.01])


@pytest.mark.parametrize("kind", ["sphere", "box", "cylinder", "capsule", "ellipsoid"])
def test_primitive_area_and_volume_match_sampling(kind):
    """Monte-Carlo volume and the analytic one agree; surface samples lie on the surface."""
    rng = np.random.default_rng(1)
    size = {"sphere": [0.03], "box": [0.01, 0.02, 0.03], "cylinder": [0.02, 0.03]}.get(
        kind, [0.02, 0.03] if kind == "capsule" else [0.03, 0.02, 0.015]
    )
    piece = ShapePiece(kind, size)
    pts = piece.sample_surface(4000, rng)
    assert np.abs(piece.sdf(pts)).max() < 1e-12
    bound = np.max(np.abs(pts), axis=0)
    cube = rng.uniform(-bound, bound, size=(200000, 3))
    mc_volume = np.mean(piece.sdf(cube) < 0) * np.prod(2 * bound)
    assert mc_volume == pytest.approx(piece.volume, rel=0.02)


# --- categories -------------------------------------------------------------------------------
@pytest.mark.parametrize("category", OBJECT_CATEGORIES)
@pytest.mark.parametrize("seed", SEEDS)
def test_object_is_graspable_sized(category, seed):
    shape = make_object(category, np.random.default_rng(seed))
    assert shape.category == category
    assert MASS_RANGE[0] <= shape.mass <= MASS_RANGE[1]
    assert 0.5 <= shape.friction <= 1.2
    pts = shape.sample_surface(500, np.random.default_rng(seed))
    extent = np.ptp(pts, axis=0)
    # Some side fits a parallel gripper and the object is neither a crumb nor a crate.
    assert extent.min() <= 0.09
    assert 0.03 <= extent.max() <= 0.12


@pytest.mark.parametrize("category", OBJECT_CATEGORIES)
@pytest.mark.parametrize("seed", SEEDS)
def test_surface_samples_lie_on_the_outer_surface(category, seed):
    shape = make_object(category, np.random.default_rng(seed))
    pts = shape.sample_surface(1000, np.random.default_rng(seed + 100))
    assert pts.shape == (1000, 3)
    assert np.abs(shape.sdf(pts)).max() < 1e-9
    # No sample is buried inside another piece: each is on some piece's surface and no
    # piece contains it.
    per_piece = np.stack([p.sdf(pts) for p in shape.pieces])
    assert np.all(per_piece >= -1e-9)


def test_surface_sampling_is_area_weighted():
    """Two boxes of different areas get samples in proportion to their exposed areas."""
    small = ShapePiece("box", [0.01, 0.01, 0.01], pos=[-0.1, 0, 0])
    large = ShapePiece("box", [0.02, 0.02, 0.02], pos=[0.1, 0, 0])
    shape = ObjectShape("others", (small, large), mass=0.1, friction=1.0)
    pts = shape.sample_surface(20000, np.random.default_rng(0))
    assert np.mean(pts[:, 0] > 0) == pytest.approx(4 / 5, abs=0.01)


def test_covered_faces_are_not_sampled():
    """A cube sitting half inside a bigger one: none of its samples are inside the big one."""
    big = ShapePiece("box", [0.03, 0.03, 0.03])
    small = ShapePiece("box", [0.01, 0.01, 0.01], pos=[0.03, 0, 0])
    shape = ObjectShape("others", (big, small), mass=0.1, friction=1.0)
    pts = shape.sample_surface(5000, np.random.default_rng(0))
    assert np.all(big.sdf(pts) >= -1e-9)
    assert np.all(small.sdf(pts) >= -1e-9)
    assert np.any(small.sdf(pts) < 1e-12)  # the protruding half is sampled


@pytest.mark.parametrize("maker", [make_cup, make_bowl, make_u_channel])
@pytest.mark.parametrize("seed", range(6))
def test_concave_objects_are_concave(maker, seed):
    rng = np.random.default_rng(seed)
    shape = ObjectShape("concave", tuple(maker(rng)), mass=0.2, friction=1.0)
    pts, probe = _probe_inside_sample_hull(shape, seed)
    # A point in the opening is inside the hull of the samples yet outside the object.
    assert shape.sdf(probe).max() > 0.01
    centre = pts.mean(axis=0)
    centre[2] = 0.5 * (pts[:, 2].min() + pts[:, 2].max())
    assert _inside_hull(ConvexHull(pts), centre[None])[0]
    assert shape.sdf(centre[None])[0] > 0.005


@pytest.mark.parametrize("seed", SEEDS)
def test_concave_category_is_concave_and_convex_category_is_convex(seed):
    concave = make_object("concave", np.random.default_rng(seed))
    _, probe = _probe_inside_sample_hull(concave, seed)
    assert concave.sdf(probe).max() > 0.01
    for category in ("convex", "cuboidal", "cylindrical"):
        convex = make_object(category, np.random.default_rng(seed))
        _, probe = _probe_inside_sample_hull(convex, seed)
        assert convex.sdf(probe).max() <= 1e-9


@pytest.mark.parametrize("seed", SEEDS)
def test_convex_category_is_a_mesh_of_its_hull(seed):
    shape = make_object("convex", np.random.default_rng(seed))
    (piece,) = shape.pieces
    assert piece.kind == "mesh"
    assert len(piece.hull.vertices) == len(piece.vertices) >= 4


# --- rest poses ---------------------------------------------------------------------------------
def _world_points(shape: ObjectShape, quat: np.ndarray, z_offset: float) -> np.ndarray:
    rot = Rotation.from_quat(quat, scalar_first=True)
    pts = np.vstack([p.hull_points() for p in shape.pieces])
    return rot.apply(pts) + [0.0, 0.0, z_offset]


@pytest.mark.parametrize("category", ["cuboidal", "cylindrical", "concave", "convex", "others"])
@pytest.mark.parametrize("seed", SEEDS)
def test_rest_pose_stands_on_a_face_over_the_centre_of_mass(category, seed):
    shape = make_object(category, np.random.default_rng(seed))
    quat, z_offset = shape.rest_pose(np.random.default_rng(seed))
    assert np.linalg.norm(quat) == pytest.approx(1.0)
    world = _world_points(shape, quat, z_offset)
    # The lowest point touches z = 0 (exact support function, not the polygonised hull).
    assert world[:, 2].min() >= -1e-9
    rot = Rotation.from_quat(quat, scalar_first=True)
    assert z_offset == pytest.approx(shape.support(rot.inv().apply([0, 0, -1.0])))
    contact = world[world[:, 2] < world[:, 2].min() + 2e-4, :2]
    polygon = ConvexHull(contact)  # raises unless >= 3 non-collinear contact points
    com_xy = rot.apply(shape.com)[:2]
    margin = -np.max(polygon.equations[:, :2] @ com_xy + polygon.equations[:, 2])
    assert margin > 0.002


def test_box_rests_on_a_face_and_cylinder_upright():
    rng = np.random.default_rng(3)
    box = ObjectShape("cuboidal", (ShapePiece("box", [0.01, 0.02, 0.03]),), 0.1, 1.0)
    quat, z = box.rest_pose(rng)
    axes = Rotation.from_quat(quat, scalar_first=True).as_matrix()
    vertical = np.argmax(np.abs(axes[2]))
    assert abs(axes[2, vertical]) == pytest.approx(1.0)
    assert z == pytest.approx(box.pieces[0].size[vertical])
    assert vertical == 0  # lowest centre of mass: the largest face down
    tall = ObjectShape("cylindrical", (ShapePiece("cylinder", [0.02, 0.05]),), 0.1, 1.0)
    for seed in range(5):
        quat, z = tall.rest_pose(np.random.default_rng(seed))
        axis = Rotation.from_quat(quat, scalar_first=True).apply([0, 0, 1.0])
        assert abs(axis[2]) == pytest.approx(1.0)
        assert z == pytest.approx(0.05)


def test_ellipsoid_rests_on_its_shortest_axis_and_yaw_is_random():
    ell = ObjectShape("spherical", (ShapePiece("ellipsoid", [0.03, 0.04, 0.02]),), 0.1, 1.0)
    yaws = []
    for seed in range(8):
        quat, z = ell.rest_pose(np.random.default_rng(seed))
        rot = Rotation.from_quat(quat, scalar_first=True)
        assert abs(rot.apply([0, 0, 1.0])[2]) == pytest.approx(1.0)
        assert z == pytest.approx(0.02)
        x_axis = rot.apply([1.0, 0, 0])
        yaws.append(np.arctan2(x_axis[1], x_axis[0]))
    assert np.ptp(yaws) > 1.0


# --- MuJoCo bodies -------------------------------------------------------------------------------
@pytest.mark.parametrize("category", OBJECT_CATEGORIES)
@pytest.mark.parametrize("seed", range(4))
def test_add_to_builds_a_matching_body(category, seed):
    shape = make_object(category, np.random.default_rng(seed))
    spec = mujoco.MjSpec()
    pos = np.array([0.3, -0.2, 0.5])
    quat = Rotation.from_euler("xyz", [0.3, -0.5, 1.0]).as_quat(scalar_first=True)
    shape.add_to(spec, name="thing", pos=pos, quat=quat)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    body = model.body("thing")
    assert body.mass[0] == pytest.approx(shape.mass, rel=1e-9)
    assert model.njnt == 1 and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    rot = Rotation.from_quat(quat, scalar_first=True)
    np.testing.assert_allclose(data.xipos[body.id], rot.apply(shape.com) + pos, atol=1e-7)
    for i, name in enumerate(shape.geom_names("thing")):
        geom = model.geom(name)
        assert geom.group[0] == GROUP_OBJECT
        assert geom.contype[0] == WORLD_CONTYPE and geom.conaffinity[0] == WORLD_CONAFFINITY
        assert geom.condim[0] in (4, 6)
        assert geom.friction[0] == pytest.approx(shape.friction)
        assert geom.bodyid[0] == body.id
        # MuJoCo's geom frame (meshes are re-centred) still puts the surface where ours is.
        piece = shape.pieces[i]
        xmat = data.geom_xmat[geom.id].reshape(3, 3)
        if piece.kind == "mesh":
            adr, num = model.mesh_vertadr[geom.dataid[0]], model.mesh_vertnum[geom.dataid[0]]
            verts = model.mesh_vert[adr : adr + num] @ xmat.T + data.geom_xpos[geom.id]
            mine = rot.apply(piece.hull_points()) + pos
            assert ConvexHull(verts).volume == pytest.approx(piece.volume, rel=1e-6)
            assert np.abs(hull_sdf(ConvexHull(verts), mine)).max() < 1e-6
        else:
            np.testing.assert_allclose(data.geom_xpos[geom.id], rot.apply(piece.pos) + pos)
            np.testing.assert_allclose(xmat, rot.as_matrix() @ piece.rotation, atol=1e-9)
            np.testing.assert_allclose(geom.size[: len(piece.size)], piece.size)


def test_add_to_gives_unique_mesh_names_for_two_objects():
    shape = make_object("convex", np.random.default_rng(0))
    spec = mujoco.MjSpec()
    shape.add_to(spec, name="a")
    shape.add_to(spec, name="b", pos=(0.5, 0, 0))
    model = spec.compile()
    assert model.nmesh == 2
    with pytest.raises(ValueError, match="name"):
        shape.add_to(spec, name="a")


def test_same_seed_same_object_and_different_seed_different_object():
    def signature(seed):
        shape = make_object("others", np.random.default_rng(seed))
        return np.concatenate(
            [np.concatenate([p.size, p.pos, p.quat]) for p in shape.pieces] + [[shape.mass]]
        )

    np.testing.assert_array_equal(signature(5), signature(5))
    assert signature(5).shape != signature(6).shape or np.any(signature(5) != signature(6))


def test_size_scale_scales_lengths_only():
    a = make_object("cuboidal", np.random.default_rng(2))
    b = make_object("cuboidal", np.random.default_rng(2), size_scale=2.0)
    np.testing.assert_allclose(b.pieces[0].size, 2 * a.pieces[0].size)
    assert b.mass == a.mass


# --- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize("category", ["blob", "", None, "Spherical"])
def test_unknown_category_raises(category):
    with pytest.raises(ValueError, match=r"category must be one of .*'spherical'.*'others'"):
        make_object(category, np.random.default_rng(0))


@pytest.mark.parametrize("scale", [0.0, -1.0, float("nan"), float("inf"), "big"])
def test_bad_size_scale_raises(scale):
    with pytest.raises(ValueError, match="size_scale"):
        make_object("spherical", np.random.default_rng(0), size_scale=scale)


def test_bad_rng_and_sample_count_raise():
    with pytest.raises(ValueError, match="rng"):
        make_object("spherical", 42)
    shape = make_object("spherical", np.random.default_rng(0))
    with pytest.raises(ValueError, match="n must be an integer"):
        shape.sample_surface(0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="points"):
        shape.sdf(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="quat"):
        shape.add_to(mujoco.MjSpec(), quat=(0, 0, 0, 0))
