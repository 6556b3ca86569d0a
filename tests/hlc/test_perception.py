"""Perception: sampling, the shape encoder and its cache, the student's object cloud."""

import json
from dataclasses import replace

import mujoco
import numpy as np
import pytest
import torch

from hlc.perception import (
    DEFAULT_ENCODER_PATH,
    ObjectCloudConfig,
    ObjectCloudSensor,
    ShapeEncoder,
    ShapeEncoderConfig,
    ShapeLatentCache,
    ball_query,
    farthest_point_sample,
    load_shape_encoder,
)
from hlc.perception.encoder_io import load_shape_checkpoint, save_shape_checkpoint
from hlc.perception.object_cloud import quat_to_mat
from hlc.perception.pretrain import PretrainConfig, load_shape_heads, make_dataset, sample_batch
from robots.b1z1.model import build_scene
from robots.conventions import RAYCAST_GROUPS
from robots.scene.objects import make_object

# Held-out accuracy of the shipped encoder was measured at ACCURACY_MEASURED (see
# hlc/assets/shape_encoder.json); the test draws other objects, so it keeps a margin.
ACCURACY_MEASURED = 0.81
ACCURACY_MARGIN = 0.15


# --- sampling -----------------------------------------------------------------------------
def _fps_brute_force(points: np.ndarray, m: int, start: int) -> list[int]:
    picked = [start]
    for _ in range(m - 1):
        d = np.min(
            [np.sum((points - points[i]) ** 2, axis=1) for i in picked], axis=0
        )  # distance of every point to the picked set
        picked.append(int(np.argmax(d)))
    return picked


def test_fps_matches_brute_force_and_picks_distinct_points():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(3, 100, 3))
    idx = farthest_point_sample(torch.from_numpy(pts), 20)
    assert idx.shape == (3, 20) and idx.dtype == torch.long
    for b in range(3):
        assert idx[b].tolist() == _fps_brute_force(pts[b], 20, 0)
        assert len(set(idx[b].tolist())) == 20


def test_fps_is_deterministic_given_a_seed():
    pts = torch.from_numpy(np.random.default_rng(1).normal(size=(4, 64, 3)))
    a = farthest_point_sample(pts, 8, torch.Generator().manual_seed(3))
    b = farthest_point_sample(pts, 8, torch.Generator().manual_seed(3))
    assert torch.equal(a, b)
    for row in range(4):
        assert a[row].tolist() == _fps_brute_force(pts[row].numpy(), 8, int(a[row, 0]))
    with pytest.raises(ValueError, match="m must be"):
        farthest_point_sample(pts, 65)


def test_ball_query_respects_the_radius_and_index_order():
    rng = np.random.default_rng(2)
    pts = torch.from_numpy(rng.uniform(-1, 1, size=(2, 200, 3)))
    centres = pts[:, :10]
    radius, k = 0.4, 8
    idx = ball_query(pts, centres, radius, k)
    assert idx.shape == (2, 10, k)
    for b in range(2):
        for m in range(10):
            d = torch.linalg.norm(pts[b] - centres[b, m], dim=1)
            inside = torch.nonzero(d <= radius).flatten().tolist()
            got = idx[b, m].tolist()
            assert all(d[i] <= radius + 1e-12 for i in got)
            expected = inside[:k] + [inside[0]] * max(0, k - len(inside))
            assert got == expected
    with pytest.raises(ValueError, match="radius"):
        ball_query(pts, centres, 0.0, k)


# --- encoder -------------------------------------------------------------------------------
def test_encoder_output_shape_and_determinism():
    torch.manual_seed(0)
    enc = ShapeEncoder().eval()
    torch.manual_seed(0)
    twin = ShapeEncoder().eval()
    x = torch.from_numpy(np.random.default_rng(3).normal(scale=0.03, size=(2, 256, 3))).float()
    with torch.no_grad():
        z = enc(x)
        assert z.shape == (2, 32)
        assert torch.equal(z, enc(x)) and torch.equal(z, twin(x))
        assert torch.all(torch.isfinite(z))
    with pytest.raises(ValueError, match="points must have shape"):
        enc(x[:, :100])


def test_encoder_config_is_validated():
    with pytest.raises(ValueError, match="latent_dim"):
        ShapeEncoderConfig(latent_dim=0)
    with pytest.raises(ValueError, match="centroids"):
        ShapeEncoderConfig(centroids=(16, 64))
    with pytest.raises(ValueError, match="radii"):
        ShapeEncoderConfig(radii=(0.01, -1.0))
    cfg = ShapeEncoderConfig()
    assert ShapeEncoderConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


def test_shipped_encoder_is_frozen_and_separates_categories():
    enc = load_shape_encoder()
    assert not enc.training and not any(p.requires_grad for p in enc.parameters())
    payload = load_shape_checkpoint()
    heads = load_shape_heads(payload, enc.config.latent_dim)
    meta = json.loads(DEFAULT_ENCODER_PATH.with_suffix(".json").read_text())
    assert meta["held_out"]["accuracy"] >= ACCURACY_MEASURED - 0.02
    # Fresh objects (seeds neither training nor the metadata's held-out set used).
    data = make_dataset(12, 5_000_000, 256, PretrainConfig().size_scale)
    clouds, _ = sample_batch(data, np.arange(len(data.labels)), np.random.default_rng(4))
    with torch.no_grad():
        logits, log_r = heads(enc(clouds))
    accuracy = float((logits.argmax(1).numpy() == data.labels).mean())
    assert accuracy >= ACCURACY_MEASURED - ACCURACY_MARGIN
    radius_error = np.abs(np.exp(log_r.numpy() - data.log_radius) - 1).mean()
    assert radius_error < 0.15


def test_load_refuses_a_mismatched_config(tmp_path):
    with pytest.raises(ValueError, match="latent_dim: file 32 vs expected 16"):
        load_shape_encoder(config=ShapeEncoderConfig(latent_dim=16))
    small = ShapeEncoder(ShapeEncoderConfig(latent_dim=8))
    path = save_shape_checkpoint(tmp_path / "small.pt", small)
    with pytest.raises(ValueError, match="latent_dim"):
        load_shape_encoder(path)
    assert load_shape_encoder(path, small.config).config.latent_dim == 8
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable"):
        load_shape_encoder(tmp_path / "junk.pt")
    with pytest.raises(FileNotFoundError):
        load_shape_encoder(tmp_path / "missing.pt")


def test_latent_cache_hits_return_the_same_array():
    cache = ShapeLatentCache()
    shape = make_object("concave", np.random.default_rng(7))
    z = cache.get(("concave", 7), shape)
    assert z.shape == (32,) and z.dtype == np.float32
    assert cache.get(("concave", 7), shape) is z
    assert (cache.hits, cache.misses, len(cache)) == (1, 1, 1)
    other = ShapeLatentCache(encoder=cache.encoder)
    assert np.array_equal(other.get("x", make_object("concave", np.random.default_rng(7))), z)
    assert not np.array_equal(cache.get(("cuboidal", 7), make_object("cuboidal", _rng(7))), z)


def _rng(seed):
    return np.random.default_rng(seed)


# --- object cloud --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def scene():
    sc = build_scene("plane", 0.25, "cuboidal", seed=3)
    return sc


def _place_robot(scene, data, distance, yaw_offset=0.0):
    """Put the base ``distance`` [m] behind the object (x), facing it, yaw offset [rad]."""
    obj = np.array(scene.info.placement.pos)
    data.qpos[0:2] = obj[:2] - [distance, 0.0]
    data.qpos[3:7] = [np.cos(yaw_offset / 2), 0.0, 0.0, np.sin(yaw_offset / 2)]
    mujoco.mj_forward(scene.model, data)
    return data.qpos[0:3].copy(), data.qpos[3:7].copy()


def _object_sdf(scene, data, points_base, base_pos, base_quat):
    """Test-only ground truth: SDF of base-frame points to the object at its true pose."""
    world = points_base @ quat_to_mat(base_quat).T + base_pos
    body = scene.model.body(scene.info.object_body).id
    local = (world - data.xpos[body]) @ data.xmat[body].reshape(3, 3)
    return scene.info.object.sdf(local)


def _sensor(scene, **overrides):
    ids = [scene.model.geom(g).id for g in scene.info.object_geoms]
    return ObjectCloudSensor(scene.model, ids, replace(ObjectCloudConfig(), **overrides))


def test_object_cloud_points_lie_on_the_object(scene):
    data = scene.make_data()
    sensor = _sensor(scene)
    pos, quat = _place_robot(scene, data, 0.8)
    pts, mask = sensor.observe(data, pos, quat)
    assert pts.shape == (64, 3) and mask.shape == (64,)
    assert pts.dtype == np.float32 and mask.dtype == np.float32
    assert mask.sum() == 64  # the zoomed window gives more than K points at 0.8 m
    sdf = _object_sdf(scene, data, pts.astype(float), pos, quat)
    assert np.median(np.abs(sdf)) < 0.004 and np.abs(sdf).max() < 0.015


def test_object_cloud_is_empty_out_of_view(scene):
    data = scene.make_data()
    sensor = _sensor(scene)
    pos, quat = _place_robot(scene, data, 0.8, yaw_offset=np.pi)
    pts, mask = sensor.observe(data, pos, quat)
    assert not mask.any() and not pts.any()


def test_accumulation_moves_old_points_with_the_base(scene):
    data = scene.make_data()
    sensor = _sensor(scene, history=2, num_points=256, max_points_per_frame=256)
    pos0, quat0 = _place_robot(scene, data, 0.9)
    pts0, mask0 = sensor.observe(data, pos0, quat0)
    n0 = int(mask0.sum())
    assert n0 > 30
    world0 = pts0[:n0].astype(float) @ quat_to_mat(quat0).T + pos0
    # Turn away: nothing new is seen, the old points come back in the new base frame.
    pos1, quat1 = _place_robot(scene, data, 1.1, yaw_offset=2.5)
    pts1, mask1 = sensor.observe(data, pos1, quat1)
    assert int(mask1.sum()) == n0
    world1 = pts1[:n0].astype(float) @ quat_to_mat(quat1).T + pos1
    assert np.allclose(np.sort(world1, axis=0), np.sort(world0, axis=0), atol=1e-5)
    assert np.abs(_object_sdf(scene, data, pts1[:n0].astype(float), pos1, quat1)).max() < 0.015
    # After ``history`` frames without the object, the buffer is empty.
    _, mask2 = sensor.observe(data, pos1, quat1)
    assert not mask2.any()
    sensor.reset()
    assert sensor.stored_points == 0


def test_window_gives_many_more_points_than_the_coarse_image(scene):
    data = scene.make_data()
    pos, quat = _place_robot(scene, data, 1.0)
    big = dict(num_points=1024, max_points_per_frame=4096, history=1)
    _, coarse = _sensor(scene, zoom=1, **big).observe(data, pos, quat)
    _, fine = _sensor(scene, **big).observe(data, pos, quat)
    assert fine.sum() >= 30 and fine.sum() >= 4 * coarse.sum()


def test_object_cloud_rejects_bad_config(scene):
    with pytest.raises(ValueError, match="num_points"):
        ObjectCloudConfig(num_points=0)
    with pytest.raises(ValueError, match="history"):
        ObjectCloudConfig(history=0)
    with pytest.raises(ValueError, match="zoom"):
        ObjectCloudConfig(zoom=1.5)
    with pytest.raises(ValueError, match="front_camera"):
        ObjectCloudConfig(front_camera="front")
    with pytest.raises(ValueError, match="wrist_site"):
        _sensor(scene, wrist_site="no_such_site")
    with pytest.raises(ValueError, match="object_geom_ids"):
        ObjectCloudSensor(scene.model, [], ObjectCloudConfig())
    data = scene.make_data()
    with pytest.raises(ValueError, match="base_quat_wxyz"):
        _sensor(scene).observe(data, np.zeros(3), np.zeros(4))


def test_pretrain_writes_a_loadable_checkpoint_and_metadata(tmp_path):
    from hlc.perception.pretrain import main

    out = tmp_path / "enc.pt"
    main(["--out", str(out), "--steps", "4", "--train-objects", "3", "--test-objects", "2"])
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["command"].startswith("python -m hlc.perception.pretrain --out")
    assert meta["seed"] == 0 and 0.0 <= meta["held_out"]["accuracy"] <= 1.0
    assert meta["encoder_config"] == ShapeEncoderConfig().to_dict()
    assert load_shape_encoder(out).config == ShapeEncoderConfig()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temp left
    with pytest.raises(ValueError, match="steps"):
        PretrainConfig(steps=2)


def test_tracking_frames_cast_only_the_window(scene):
    data = scene.make_data()
    sensor = _sensor(scene, acquire_every=3)
    coarse = sum(c.config.width * c.config.height for c in sensor.cameras)
    rays, counts = [], []
    for f in range(4):
        pos, quat = _place_robot(scene, data, 1.0 - 0.03 * f)
        _, mask = sensor.observe(data, pos, quat)
        rays.append(sensor.last_rays)
        counts.append(int(mask.sum()))
    assert rays[0] > coarse and rays[3] > coarse  # acquisition frames
    assert 0 < rays[1] < coarse and 0 < rays[2] < coarse  # window only
    assert min(counts) >= 30


def test_sensor_seed_changes_the_noise(scene):
    data = scene.make_data()
    pos, quat = _place_robot(scene, data, 0.8)
    a = _sensor(scene, seed=1).frame_points(data)
    b = _sensor(scene, seed=1).frame_points(data)
    c = _sensor(scene, seed=2).frame_points(data)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def _full_cast(model, data, origin, vec, static):
    geom, dist = np.empty(len(vec), np.int32), np.empty(len(vec))
    mujoco.mj_multiRay(
        model, data, origin, vec.reshape(-1), RAYCAST_GROUPS, static, -1, geom, dist, None,
        len(vec), 10.0,
    )  # fmt: skip
    return geom, dist


@pytest.mark.parametrize(("terrain", "height"), [("heightfield", 0.0), ("trimesh", 0.3)])
def test_two_pass_cast_equals_one_full_cast_on_the_object_rays(terrain, height):
    sc = build_scene(terrain, height, "concave", seed=4)
    data = sc.make_data()
    _place_robot(sc, data, 0.7)
    ids = np.array(sorted(sc.model.geom(g).id for g in sc.info.object_geoms), np.int32)
    cam = _sensor(sc).cameras[0]
    assert cam.two_pass
    obj = np.array(sc.info.placement.pos)
    low, high = [-0.1, -0.1, -0.08], [0.1, 0.1, 0.1]
    targets = obj + np.random.default_rng(0).uniform(low, high, (4000, 3))
    # from the camera, and from under the ground (there the terrain hides the object)
    for origin, hidden in ((data.site_xpos[cam.camera.site_id].copy(), False),
                           (np.r_[obj[:2], -0.05], True)):  # fmt: skip
        vec = (targets - origin) / np.linalg.norm(targets - origin, axis=1)[:, None]
        geom, dist, obj = cam._cast(data, origin, vec, 10.0, ids)
        full_g, full_d = _full_cast(sc.model, data, origin, vec, 1)
        on_obj = np.isin(full_g, ids)
        assert np.array_equal(np.isin(geom, ids), on_obj)
        assert np.array_equal(obj, np.flatnonzero(on_obj))
        assert np.array_equal(dist[on_obj], full_d[on_obj])
        moving_only = np.isin(_full_cast(sc.model, data, origin, vec, 0)[0], ids)
        if hidden:  # the second pass mattered: the first alone sees the object there
            assert (moving_only & ~on_obj).sum() > 100
        else:
            assert on_obj.sum() > 100 and (~on_obj).sum() > 100


def test_two_pass_sensor_gives_the_single_cast_clouds():
    sc = build_scene("heightfield", 0.0, "cuboidal", seed=2)
    data = sc.make_data()
    fast, full = _sensor(sc, seed=5), _sensor(sc, seed=5)
    for cam in full.cameras:
        cam.two_pass = False
    seen = 0
    for distance, yaw in ((0.6, 0.0), (0.8, 0.2), (1.0, -0.3), (0.9, 0.0), (0.7, 0.1)):
        pos, quat = _place_robot(sc, data, distance, yaw)
        a, b = fast.observe(data, pos, quat), full.observe(data, pos, quat)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
        assert fast.last_rays == full.last_rays
        seen += int(a[1].sum())
    assert seen > 0


def test_cloud_benchmark_by_category_prints_each_category_and_refuses_bad_seeds(capsys):
    from hlc.perception import cloud_benchmark
    from robots.scene.objects import OBJECT_CATEGORIES

    cloud_benchmark.main(["--by-category", "--seeds", "1"])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(OBJECT_CATEGORIES)
    walk_ins = len(cloud_benchmark.HEIGHTS) * len(cloud_benchmark.DISTANCES)
    for line in lines:
        words = line.split()
        points, share = float(words[3]), float(words[-3])
        assert points > 0 and 0.0 <= share <= 1.0
        assert f"({walk_ins} walk-ins)" in line
    with pytest.raises(SystemExit):
        cloud_benchmark.main(["--by-category", "--seeds", "0"])
    assert "--seeds must be >= 1" in capsys.readouterr().err
