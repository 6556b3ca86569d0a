"""Ray-cast depth camera: depth, segmentation, point clouds, noise, batch, validation.

The reference values are computed here, independently of the camera: the test's own
pinhole rays and an analytic ray/box (slab) and ray/plane intersection.
"""

from __future__ import annotations

import math

import mujoco
import mujoco.batch
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robots.conventions import GROUP_HIDDEN, GROUP_OBJECT, GROUP_VISUAL, GROUP_WORLD
from robots.sensors import (
    DepthCamera,
    DepthCameraConfig,
    backproject,
    object_point_cloud,
)

BOX_POS = np.array([0.5, 0.0, 0.3])
BOX_HALF = np.array([0.15, 0.1, 0.2])
BOX_ROT = Rotation.from_euler("z", 25.0, degrees=True)
CAM_POS = np.array([-0.5, 0.05, 0.55])
BASE_POS = np.array([0.2, -0.3, 0.1])
BASE_ROT = Rotation.from_euler("zyx", [40.0, 10.0, 5.0], degrees=True)
W, H, FOVY, FAR = 64, 48, 58.0, 3.0
SIGMA = 0.002


def look_at(pos: np.ndarray, target: np.ndarray, roll_deg: float) -> np.ndarray:
    """Camera-to-world rotation looking from pos at target (MuJoCo camera axes)."""
    fwd = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    mat = np.column_stack([right, up, -fwd])
    return mat @ Rotation.from_euler("z", roll_deg, degrees=True).as_matrix()


CAM_MAT = look_at(CAM_POS, BOX_POS + [0.0, 0.0, 0.05], roll_deg=20.0)


def quat(rot: Rotation) -> np.ndarray:
    return rot.as_quat(scalar_first=True)


def build_model(box_slide: bool = False) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.option.gravity = [0.0, 0.0, 0.0]
    world = spec.worldbody
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.1], group=GROUP_WORLD
    )
    box = world.add_body(name="box", pos=BOX_POS, quat=quat(BOX_ROT), mocap=not box_slide)
    if box_slide:
        box.add_joint(name="slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
    box.add_geom(
        name="box", type=mujoco.mjtGeom.mjGEOM_BOX, size=BOX_HALF, group=GROUP_OBJECT,
        contype=0, conaffinity=0,
    )  # fmt: skip
    cam_quat = quat(Rotation.from_matrix(CAM_MAT))
    cam = world.add_body(name="cam_body", pos=CAM_POS, quat=cam_quat, mocap=True)
    cam.add_site(name="cam")
    # geoms in the line of sight that the camera must not see
    between = 0.5 * (CAM_POS + BOX_POS)
    for name, group in (("decor", GROUP_VISUAL), ("hidden", GROUP_HIDDEN)):
        world.add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0], pos=between,
            group=group, contype=0, conaffinity=0,
        )  # fmt: skip
    world.add_body(name="base", pos=BASE_POS, quat=quat(BASE_ROT))
    return spec.compile()


def forward(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return data


def config(**kwargs: float) -> DepthCameraConfig:
    base = {"width": W, "height": H, "fovy": FOVY, "far": FAR, "noise_std": 0.0}
    return DepthCameraConfig(**{**base, **kwargs})


def reference(cam_pos: np.ndarray, cam_mat: np.ndarray, box_pos: np.ndarray):
    """Analytic z-depth and hit ('box', 'floor', 'miss') per pixel, before clipping."""
    f = 0.5 * H / math.tan(math.radians(FOVY) / 2)
    jj, ii = np.meshgrid(np.arange(W), np.arange(H))
    rays = np.stack([(jj + 0.5 - W / 2) / f, (H / 2 - ii - 0.5) / f, -np.ones((H, W))], -1)
    d = rays @ cam_mat.T  # world direction; point = cam_pos + t d with t the z-depth
    rb = BOX_ROT.as_matrix()
    o, db = rb.T @ (cam_pos - box_pos), d @ rb
    with np.errstate(divide="ignore"):
        t1, t2 = (-BOX_HALF - o) / db, (BOX_HALF - o) / db
    tmin, tmax = np.minimum(t1, t2).max(-1), np.maximum(t1, t2).min(-1)
    t_box = np.where((tmax >= tmin) & (tmin > 0), tmin, np.inf)
    t_floor = np.where(d[..., 2] < 0, -cam_pos[2] / np.minimum(d[..., 2], -1e-12), np.inf)
    t = np.minimum(t_box, t_floor)
    hit = np.where(t_box < t_floor, "box", np.where(np.isfinite(t_floor), "floor", "miss"))
    return t, hit


def box_surface_distance(points_world: np.ndarray, box_pos: np.ndarray) -> np.ndarray:
    """Unsigned distance of world points to the box's surface in [m]."""
    p = np.abs((points_world - box_pos) @ BOX_ROT.as_matrix()) - BOX_HALF
    outside = np.linalg.norm(np.maximum(p, 0.0), axis=1)
    return np.abs(outside + np.minimum(p.max(axis=1), 0.0))


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model()


def test_depth_matches_analytic_distance(model: mujoco.MjModel) -> None:
    data = forward(model)
    t, hit = reference(CAM_POS, CAM_MAT, BOX_POS)
    expected = np.where((hit != "miss") & (t <= FAR), t, 0.0)
    assert (hit == "box").sum() > 100 and ((hit == "floor") & (t > FAR)).any()

    image = DepthCamera(model, "cam", config()).render(model, data)
    assert image.depth.dtype == np.float32 and image.depth.shape == (H, W)
    np.testing.assert_allclose(image.depth, expected, rtol=0, atol=1e-5)
    np.testing.assert_allclose(image.pose.pos, CAM_POS, atol=1e-12)
    np.testing.assert_allclose(image.pose.mat, CAM_MAT, atol=1e-9)

    noisy = DepthCamera(model, "cam", config(noise_std=SIGMA, seed=3)).render(model, data)
    box = hit == "box"
    assert np.all(np.abs(noisy.depth[box] - expected[box]) < 4 * SIGMA)
    err = (noisy.depth - expected)[expected > 0]
    assert 0.9 * SIGMA < err.std() < 1.1 * SIGMA and abs(err.mean()) < 0.2 * SIGMA


def test_image_axes_follow_mujoco_camera_convention() -> None:
    spec = mujoco.MjSpec()
    spec.worldbody.add_site(name="down", pos=[0, 0, 2])  # identity: looks along world -z
    for pos in ([0.5, 0, 0.5], [0, 0.5, 0.5]):  # world +x = image right, +y = image up
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0], pos=pos)
    model = spec.compile()
    image = DepthCamera(model, "down", config()).render(model, forward(model))
    rows, cols = np.nonzero(image.geom_id == 0)
    assert cols.min() > W / 2 and abs(rows.mean() - (H - 1) / 2) < 1
    rows, cols = np.nonzero(image.geom_id == 1)
    assert rows.max() < H / 2 and abs(cols.mean() - (W - 1) / 2) < 1


def test_segmentation_isolates_the_box(model: mujoco.MjModel) -> None:
    image = DepthCamera(model, "cam", config()).render(model, forward(model))
    t, hit = reference(CAM_POS, CAM_MAT, BOX_POS)
    box_id, floor_id = model.geom("box").id, model.geom("floor").id
    np.testing.assert_array_equal(image.geom_id == box_id, hit == "box")
    np.testing.assert_array_equal(image.geom_id == floor_id, (hit == "floor") & (t <= FAR))
    np.testing.assert_array_equal(image.geom_id == -1, image.depth == 0)
    assert box_id != floor_id and set(np.unique(image.geom_id)) == {-1, box_id, floor_id}


@pytest.mark.parametrize("noise_std", [0.0, SIGMA])
def test_object_cloud_lies_on_box_in_base_frame(model: mujoco.MjModel, noise_std: float) -> None:
    data = forward(model)
    base = model.body("base").id
    camera = DepthCamera(model, "cam", config(noise_std=noise_std, seed=7))
    image = camera.render(model, data)
    points = object_point_cloud(image, [model.geom("box").id], data.xpos[base], data.xmat[base])
    assert points.shape == ((image.geom_id == model.geom("box").id).sum(), 3)
    world = points @ BASE_ROT.as_matrix().T + BASE_POS  # base frame -> world
    dist = box_surface_distance(world, BOX_POS)
    if noise_std == 0.0:
        assert dist.max() < 1e-5
    else:  # a depth error e moves a point by e * |ray| <= 1.1 e off the surface
        bound = 3 * noise_std * 1.1 + 1e-6
        assert np.mean(dist < bound) > 0.99 and dist.max() < 5 * noise_std
        assert dist.mean() > 0.3 * noise_std  # the noise reaches the cloud
    # without the base transform the cloud is not on the box
    assert box_surface_distance(points, BOX_POS).max() > 0.05


def test_backproject_camera_frame_and_mask(model: mujoco.MjModel) -> None:
    image = DepthCamera(model, "cam", config()).render(model, forward(model))
    t, hit = reference(CAM_POS, CAM_MAT, BOX_POS)
    mask = np.zeros((H, W), bool)
    mask[H // 2 :, :] = True  # lower half, misses included: they are dropped
    points = backproject(image, mask)
    keep = mask & (image.depth > 0)
    assert points.shape == (keep.sum(), 3)
    np.testing.assert_allclose(-points[:, 2], t[keep], atol=1e-5)
    world = points @ CAM_MAT.T + CAM_POS
    on_floor = (hit == "floor")[keep]
    np.testing.assert_allclose(world[on_floor, 2], 0.0, atol=1e-5)


def test_noise_is_seeded(model: mujoco.MjModel) -> None:
    data = forward(model)

    def render(seed: int, dropout: float = 0.0) -> np.ndarray:
        cam = DepthCamera(model, "cam", config(noise_std=SIGMA, seed=seed, dropout=dropout))
        return np.stack([cam.render(model, data).depth for _ in range(2)])

    a, b, c = render(1), render(1), render(2)
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c) and np.any(a[0] != a[1])  # seeds differ, the stream advances
    clean = DepthCamera(model, "cam", config()).render(model, data).depth > 0
    d1, d2 = render(5, dropout=0.3), render(5, dropout=0.3)
    np.testing.assert_array_equal(d1, d2)
    assert np.all(d1[:, ~clean] == 0)
    assert 0.25 < np.mean(d1[:, clean] == 0) < 0.35


@pytest.mark.parametrize("dropout", [0.0, 0.3])
def test_finish_at_equals_finish_at_its_pixels(model: mujoco.MjModel, dropout: float) -> None:
    cfg = config(noise_std=SIGMA, seed=3, dropout=dropout, near=0.5)
    full, part = DepthCamera(model, "cam", cfg), DepthCamera(model, "cam", cfg)
    rng = np.random.default_rng(0)
    n = W * H
    for _ in range(3):  # the generators stay in step
        dist = rng.uniform(-1.0, 2.0 * FAR, n)  # misses, too near, too far, valid
        geom = rng.integers(-1, 3, n).astype(np.int32)
        pixels = np.flatnonzero(rng.random(n) < 0.3)
        depth, ids = full._finish(dist, geom.copy())
        kept, kept_depth = part._finish_at(dist, geom, pixels)
        valid = ids[pixels] >= 0
        assert valid.any() and not valid.all()
        np.testing.assert_array_equal(kept, pixels[valid])
        assert kept_depth.dtype == np.float32
        np.testing.assert_array_equal(kept_depth, depth[kept])


def test_render_batch_matches_render(model: mujoco.MjModel) -> None:
    nsim = 5
    batch = mujoco.batch.Batch(model, nsim, nthread=2)
    DepthCamera.bind(batch)
    mocap_pos = batch.bind("mocap_pos")  # box and camera; starts at the model's pose
    mocap_pos += np.random.default_rng(0).uniform(-0.05, 0.05, mocap_pos.shape)
    batch.forward()
    camera = DepthCamera(model, "cam", config())
    out = camera.render_batch(batch)
    assert out.depth.shape == (nsim, H, W) and out.geom_id.dtype == np.int32
    data = mujoco.MjData(model)
    for k in range(nsim):
        data.mocap_pos[:] = mocap_pos[k]
        mujoco.mj_forward(model, data)
        image = camera.render(model, data)
        np.testing.assert_allclose(out.depth[k], image.depth, atol=1e-6)
        np.testing.assert_array_equal(out.geom_id[k], image.geom_id)
    assert np.any(out.depth[0] != out.depth[1])  # the poses differ


def test_render_batch_after_step_with_moving_box() -> None:
    model = build_model(box_slide=True)
    batch = mujoco.batch.Batch(model, 3, nthread=1)
    DepthCamera.bind(batch)
    batch.bind("qvel")[:, 0] = [-2.0, 0.0, 2.0]  # box slides sideways at 2 m/s
    batch.step(nstep=10, stage=mujoco.mjtStage.mjSTAGE_POS)
    camera = DepthCamera(model, "cam", config())
    out = camera.render_batch(batch)
    data = mujoco.MjData(model)
    for k in range(3):
        data.qpos[:] = batch.bind("qpos")[k]
        mujoco.mj_forward(model, data)
        np.testing.assert_array_equal(out.geom_id[k], camera.render(model, data).geom_id)
    assert np.any(out.geom_id[0] != out.geom_id[2])


def test_render_batch_requires_bound_poses(model: mujoco.MjModel) -> None:
    batch = mujoco.batch.Batch(model, 2, nthread=1)
    batch.forward()
    camera = DepthCamera(model, "cam", config())
    with pytest.raises(RuntimeError, match="bind"):
        camera.render_batch(batch)
    batch.forward()  # now bound by the failed call, and computed
    assert camera.render_batch(batch).depth.any()


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"width": 0}, "width"),
        ({"width": -4}, "width"),
        ({"width": 32.0}, "width"),
        ({"height": 0}, "height"),
        ({"fovy": 0.0}, "fovy"),
        ({"fovy": 180.0}, "fovy"),
        ({"fovy": -30.0}, "fovy"),
        ({"fovy": float("nan")}, "fovy"),
        ({"near": 0.0}, "near"),
        ({"near": 2.0, "far": 1.0}, "far"),
        ({"noise_std": -0.001}, "noise_std"),
        ({"dropout": 1.5}, "dropout"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_config_raises(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=rf"^{name} must"):
        DepthCameraConfig(**kwargs)


def test_bad_arguments_raise(model: mujoco.MjModel) -> None:
    with pytest.raises(ValueError, match=r"^site must be one of 'cam'; got 'nose'"):
        DepthCamera(model, "nose")
    with pytest.raises(ValueError, match=r"^config must"):
        DepthCamera(model, "cam", {"width": 16})
    image = DepthCamera(model, "cam", config()).render(model, forward(model))
    with pytest.raises(ValueError, match="^mask must"):
        backproject(image, np.ones((H, W + 1), bool))
    with pytest.raises(ValueError, match="^mask must"):
        backproject(image, np.ones((H, W)))
    with pytest.raises(ValueError, match="^config must"):
        backproject(image, np.ones((H, W), bool), config(width=W // 2))
    with pytest.raises(ValueError, match="^base_mat must"):
        object_point_cloud(image, [1], np.zeros(3), 2 * np.eye(3))
    with pytest.raises(ValueError, match="^object_geom_ids must"):
        object_point_cloud(image, [], np.zeros(3), np.eye(3))
    batch = mujoco.batch.Batch(model, 1, nthread=1)
    with pytest.raises(ValueError, match="^site_id must"):
        DepthCamera(model, "cam").render_batch(batch, site_id=model.nsite)
