"""Object-cloud points vs distance, and cost per frame.

Run ``python -m hlc.perception.cloud_benchmark`` (about a minute).

For every table height and object category, the robot stands facing the object at a
range of distances from its base (stand pose) and walks in (0.5 m/s at 10 Hz, yawing);
printed per sensor configuration: the points one frame yields, the share of frames whose
K-point output holds at least 30 points, the rays cast and the time per frame.
"""

from __future__ import annotations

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


def main() -> None:
    """Run the walk-ins and print one block per configuration."""
    configs = _configs()
    first: dict = {}
    full: dict = {}
    times: dict = {k: [] for k in configs}
    rays: dict = {k: [] for k in configs}
    for h in HEIGHTS:
        for ci, category in enumerate(OBJECT_CATEGORIES):
            scene = build_scene("plane", h, category, seed=ci + 10 * round(h * 10))
            model, data = scene.model, scene.make_data()
            ids = [model.geom(g).id for g in scene.info.object_geoms]
            obj = np.array(scene.info.placement.pos)
            for name, cfg in configs.items():
                sensor = ObjectCloudSensor(model, ids, cfg)
                for dist in DISTANCES:
                    sensor.reset()
                    for f in range(FRAMES):
                        yaw = 0.2 * np.sin(0.5 * f)
                        data.qpos[0:2] = obj[:2] + [-dist + 0.05 * f, 0.02 * f]
                        data.qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
                        mujoco.mj_forward(model, data)
                        t = time.perf_counter()
                        _, mask = sensor.observe(data, data.qpos[:3].copy(), data.qpos[3:7])
                        times[name].append(time.perf_counter() - t)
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
    main()
