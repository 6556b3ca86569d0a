"""``hlc demo``: build a scene, stand the robot under joint PD, render a PNG, print metrics."""

from __future__ import annotations

import io
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

from hlc.io import atomic_write_bytes, atomic_write_json


@dataclass(frozen=True)
class DemoConfig:
    """Options of ``hlc demo``."""

    terrain: Literal["plane", "heightfield", "trimesh"] = "plane"
    """Terrain under the robot."""
    table_height: float = 0.3
    """Table-top height in [m], in [0, 0.6] (0: the object lies on the ground)."""
    object_category: Literal[
        "spherical", "cuboidal", "cylindrical", "concave", "convex", "others"
    ] = "cuboidal"
    """Category of the procedurally generated object on the table."""
    seed: int = 0
    """Seed of the terrain, object and pose."""
    seconds: float = 3.0
    """Simulated time in [s]."""
    out: Path = Path("demo_out")
    """Folder for ``demo.png`` and ``metrics.json``."""
    width: int = 640
    """Image width in pixels."""
    height: int = 480
    """Image height in pixels."""


def _check(cfg: DemoConfig) -> None:
    from robots.validation import check_int, check_range

    check_range("seconds", cfg.seconds, 0.01, 600.0)
    check_int("width", cfg.width, 16, 4096)
    check_int("height", cfg.height, 16, 4096)
    if cfg.out.exists() and not cfg.out.is_dir():
        raise ValueError(f"out must be a folder; {str(cfg.out)!r} is a file")


def run_demo(cfg: DemoConfig) -> dict:
    """Run the demo; return the metrics it printed and saved."""
    _check(cfg)
    import mujoco
    import numpy as np
    from PIL import Image

    from robots import b1z1
    from robots.b1z1.stand import StandPD
    from robots.conventions import RENDER_GROUPS

    scene = b1z1.build_scene(cfg.terrain, cfg.table_height, cfg.object_category, cfg.seed)
    model = scene.model
    data = scene.make_data()
    pd = StandPD(model)
    base = model.body(b1z1.constants.BASE_BODY).id
    z0 = float(data.xpos[base, 2])
    obj = model.body("object").id if cfg.object_category else -1
    obj0 = data.xpos[obj].copy() if obj >= 0 else None
    steps = int(round(cfg.seconds / model.opt.timestep))
    max_tilt = 0.0
    start = time.perf_counter()
    for _ in range(steps):
        pd(data)
        mujoco.mj_step(model, data)
        up = data.xmat[base].reshape(3, 3)[:, 2]
        max_tilt = max(max_tilt, float(np.degrees(np.arccos(np.clip(up[2], -1, 1)))))
    wall = time.perf_counter() - start
    metrics = {
        "config": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(cfg).items()},
        "sim_seconds": steps * model.opt.timestep,
        "realtime_factor": steps * model.opt.timestep / wall,
        "base_height_start_m": z0,
        "base_height_end_m": float(data.xpos[base, 2]),
        "max_tilt_deg": max_tilt,
        "fell": bool(data.xpos[base, 2] < 0.25 or max_tilt > 45),
        "object_displacement_m": (
            float(np.linalg.norm(data.xpos[obj] - obj0)) if obj0 is not None else None
        ),
    }
    renderer = mujoco.Renderer(model, cfg.height, cfg.width)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [0.5, 0.0, 0.35]
    cam.distance, cam.azimuth, cam.elevation = 2.6, 135.0, -22.0
    option = mujoco.MjvOption()
    option.geomgroup[:] = RENDER_GROUPS
    renderer.update_scene(data, cam, scene_option=option)
    buf = io.BytesIO()
    Image.fromarray(renderer.render()).save(buf, format="PNG")
    renderer.close()
    png = atomic_write_bytes(cfg.out / "demo.png", buf.getvalue())
    atomic_write_json(cfg.out / "metrics.json", metrics)
    print(
        f"demo: {metrics['sim_seconds']:.1f} s simulated at {metrics['realtime_factor']:.1f}x "
        f"real time | base z {z0:.3f} -> {metrics['base_height_end_m']:.3f} m | "
        f"max tilt {max_tilt:.1f} deg | fell {metrics['fell']} | object moved "
        f"{metrics['object_displacement_m']} m | image {png}"
    )
    return json.loads(json.dumps(metrics))
