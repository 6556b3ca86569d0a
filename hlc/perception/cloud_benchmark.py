"""Object-cloud points vs distance, and cost per frame.

Run ``python -m hlc.perception.cloud_benchmark`` (about a minute).

For every table height and object category, the robot stands facing the object at a
range of distances from its base (stand pose) and walks in (0.5 m/s at 10 Hz, yawing);
printed per sensor configuration: the points one frame yields, the share of frames whose
K-point output holds at least 30 points, the rays cast and the time per frame.

``--by-category`` prints the same point counts per object category instead, for the
default sensor only, over ``--seeds`` objects per category and table height.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace

import mujoco
import numpy as np

from hlc.perception.object_cloud import ObjectCloudConfig, ObjectCloudSensor
from robots.b1z1.model import build_scene
from robots.scene.objects import OBJECT_CATEGORIES

DISTANCES = (0.6, 0.8, 1.0, 1.2)
"""Horizontal distances in [m] from the base origin to the object."""
HEIGHTS = (0.0, 0.1, 0.25, 0.4, 0.5)
"""Table heights in [m]."""
FRAMES = 8
"""Frames per walk-in."""


def _configs() -> dict[str, ObjectCloudConfig]:
    base = ObjectCloudConfig()

    def coarse(w: int, h: int) -> ObjectCloudConfig:
        cams = {
            "front_camera": replace(base.front_camera, width=w, height=h),
            "wrist_camera": replace(base.wrist_camera, width=w, height=h),
        }
        return replace(base, zoom=1, acquire_every=1, **cams)

    return {
        "default (48x36, zoom<=4, acquire_every=3)": base,
        "48x36, zoom<=4, acquire_every=1": replace(base, acquire_every=1),
        "48x36, no window": coarse(48, 36),
        "96x72, no window": coarse(96, 72),
    }


def _walk_in(model, data, sensor: ObjectCloudSensor, obj: np.ndarray, dist: float):
    """Yield ``(frame, mask, seconds)`` of one walk-in towards ``obj`` from ``dist``."""
    sensor.reset()
    for f in range(FRAMES):
        yaw = 0.2 * np.sin(0.5 * f)
        data.qpos[0:2] = obj[:2] + [-dist + 0.05 * f, 0.02 * f]
        data.qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        mujoco.mj_forward(model, data)
        t = time.perf_counter()
        _, mask = sensor.observe(data, data.qpos[:3].copy(), data.qpos[3:7])
        yield f, mask, time.perf_counter() - t


def _scene(h: float, ci: int, category: str, rep: int = 0):
    """Return ``(model, data, object geom ids, object position)`` of one seeded scene."""
    scene = build_scene("plane", h, category, seed=ci + 10 * round(h * 10) + 100 * rep)
    model = scene.model
    ids = [model.geom(g).id for g in scene.info.object_geoms]
    return model, scene.make_data(), ids, np.array(scene.info.placement.pos)


def by_category(seeds: int = 3) -> None:
    """Print the default sensor's point counts per object category."""
    cfg = ObjectCloudConfig()
    for ci, category in enumerate(OBJECT_CATEGORIES):
        first, full = [], []
        for rep in range(seeds):
            for h in HEIGHTS:
                model, data, ids, obj = _scene(h, ci, category, rep)
                sensor = ObjectCloudSensor(model, ids, cfg)
                for dist in DISTANCES:
                    for f, mask, _ in _walk_in(model, data, sensor, obj, dist):
                        if f == 0:
                            first.append(sensor.stored_points)
                        full.append(mask.sum() >= 30)
        print(
            f"{category:12s} first frame {np.mean(first):4.0f} points "
            f"(p10 {np.percentile(first, 10):3.0f})"
            f"  walk-in frames with >= 30 of K: {np.mean(full):.2f}"
            f"  ({len(first)} walk-ins)"
        )


def main(argv: list[str] | tuple[str, ...] = ()) -> None:
    """Run the walk-ins and print one block per configuration (or per category)."""
    parser = argparse.ArgumentParser(prog="python -m hlc.perception.cloud_benchmark")
    parser.add_argument("--by-category", action="store_true", help="per object category")
    parser.add_argument("--seeds", type=int, default=3, help="objects per category and height")
    args = parser.parse_args(list(argv))
    if args.seeds < 1:
        parser.error(f"--seeds must be >= 1, got {args.seeds}")
    if args.by_category:
        by_category(args.seeds)
        return
    configs = _configs()
    first: dict = {}
    full: dict = {}
    times: dict = {k: [] for k in configs}
    rays: dict = {k: [] for k in configs}
    for h in HEIGHTS:
        for ci, category in enumerate(OBJECT_CATEGORIES):
            model, data, ids, obj = _scene(h, ci, category)
            for name, cfg in configs.items():
                sensor = ObjectCloudSensor(model, ids, cfg)
                for dist in DISTANCES:
                    for f, mask, dt in _walk_in(model, data, sensor, obj, dist):
                        times[name].append(dt)
                        rays[name].append(sensor.last_rays)
                        if f == 0:
                            first.setdefault((name, dist), []).append(sensor.stored_points)
                        full.setdefault((name, dist), []).append(mask.sum() >= 30)
    for name in configs:
        print(
            f"{name}: {1e3 * np.median(times[name]):.2f} ms/frame median "
            f"({1e3 * np.mean(times[name]):.2f} mean), {np.mean(rays[name]):.0f} rays/frame"
        )
        for dist in DISTANCES:
            n = np.array(first[(name, dist)])
            print(
                f"  {dist:.1f} m: first frame {n.mean():5.0f} points "
                f"(p10 {np.percentile(n, 10):3.0f})"
                f"  walk-in frames with >= 30 of K: {np.mean(full[(name, dist)]):.2f}"
            )


if __name__ == "__main__":
    main(sys.argv[1:])
