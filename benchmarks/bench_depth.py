"""Time one ray-cast depth image per camera: ``mj_multiRay`` and ``Batch.ray``.

    python benchmarks/bench_depth.py                     # stand-in scene
    python benchmarks/bench_depth.py --scene pkg.mod:fn  # fn() -> BenchScene

For each camera and resolution it reports the median and p90 time per image in [ms] over
``renders`` calls: ``DepthCamera.render`` (one ``mj_multiRay``, noise included), the bare
``mj_multiRay`` call, and ``DepthCamera.render_batch`` (``Batch.ray``, which also runs
``mj_kinematics`` per simulation) divided by the number of simulations. Writes
``results/depth.json`` and ``results/depth.md`` atomically.
"""

from __future__ import annotations

import datetime
import importlib
import json
import os
import platform
import shlex
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import NamedTuple

import mujoco
import mujoco.batch
import numpy as np
import tyro

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robots.conventions import (  # noqa: E402
    GROUP_OBJECT,
    GROUP_ROBOT,
    GROUP_WORLD,
    RAYCAST_GROUPS,
    ROBOT_CONAFFINITY,
    ROBOT_CONTYPE,
)
from robots.sensors import DepthCamera, DepthCameraConfig  # noqa: E402


class BenchScene(NamedTuple):
    """A model to benchmark and the names of its camera sites."""

    model: mujoco.MjModel
    sites: tuple[str, ...]
    name: str


SceneBuilder = Callable[[], BenchScene]


def stand_in_scene(seed: int = 0) -> BenchScene:
    """Build a robot-sized stand-in: plane, table, robot primitives, 24 objects, 2 cameras."""
    g = mujoco.mjtGeom
    rng = np.random.default_rng(seed)
    spec = mujoco.MjSpec()
    world = spec.worldbody
    world.add_geom(type=g.mjGEOM_PLANE, size=[10, 10, 0.1], group=GROUP_WORLD)
    world.add_geom(type=g.mjGEOM_BOX, size=[0.4, 0.6, 0.02], pos=[1.0, 0, 0.4], group=GROUP_WORLD)
    for x in (0.65, 1.35):  # table legs
        for y in (-0.55, 0.55):
            world.add_geom(type=g.mjGEOM_CYLINDER, size=[0.02, 0.19, 0], pos=[x, y, 0.19])
    robot = world.add_body(name="trunk", pos=[0, 0, 0.5])
    robot_geom = {"group": GROUP_ROBOT, "contype": ROBOT_CONTYPE, "conaffinity": ROBOT_CONAFFINITY}
    robot.add_geom(type=g.mjGEOM_BOX, size=[0.4, 0.15, 0.08], **robot_geom)
    for x in (0.3, -0.3):
        for y in (0.13, -0.13):  # thigh and calf capsules
            robot.add_geom(type=g.mjGEOM_CAPSULE, size=[0.04, 0.12, 0], pos=[x, y, -0.15],
                           **robot_geom)  # fmt: skip
            robot.add_geom(type=g.mjGEOM_CAPSULE, size=[0.03, 0.12, 0], pos=[x, y, -0.38],
                           **robot_geom)  # fmt: skip
    for fromto in ([0.1, 0, 0.1, 0.1, 0, 0.5], [0.1, 0, 0.5, 0.5, 0, 0.4]):  # arm links
        robot.add_geom(type=g.mjGEOM_CAPSULE, size=[0.04, 0, 0], fromto=fromto, **robot_geom)
    robot.add_geom(type=g.mjGEOM_BOX, size=[0.03, 0.05, 0.05], pos=[0.55, 0, 0.33], **robot_geom)
    # head camera at the trunk's front, pitched 30 deg down; wrist camera looking down
    head = robot.add_site(name="head_cam", pos=[0.42, 0, 0.05])
    head.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    head.alt.xyaxes = [0, -1, 0, np.sin(np.radians(30)), 0, np.cos(np.radians(30))]
    robot.add_site(name="wrist_cam", pos=[0.55, 0, 0.25])  # identity: looks along -z
    kinds = [g.mjGEOM_BOX, g.mjGEOM_SPHERE, g.mjGEOM_CAPSULE, g.mjGEOM_CYLINDER,
             g.mjGEOM_ELLIPSOID]  # fmt: skip
    for i in range(24):  # objects on the table and the floor around it
        on_table = i < 12
        x, y = rng.uniform([0.7, -0.5], [1.3, 0.5]) if on_table else rng.uniform(-3, 3, 2) + 2
        size = rng.uniform(0.02, 0.06, 3)
        z = (0.42 if on_table else 0.0) + size.max()
        world.add_geom(type=kinds[i % len(kinds)], size=size, pos=[x, y, z], group=GROUP_OBJECT)
    model = spec.compile()
    return BenchScene(model, ("head_cam", "wrist_cam"), f"stand-in ({model.ngeom} geoms)")


def _b1z1_scene(terrain: str) -> BenchScene:
    from robots import b1z1

    scene = b1z1.build_scene(terrain, table_height=0.3, object_category="cuboidal", seed=0)
    name = f"B1+Z1 {terrain}, table 0.3 m, cuboidal object ({scene.model.ngeom} geoms)"
    return BenchScene(scene.model, b1z1.CAMERAS, name)


def b1z1_plane_scene() -> BenchScene:
    """Build the real B1 + Z1 scene on the plane (``--scene b1z1-plane``)."""
    return _b1z1_scene("plane")


def b1z1_trimesh_scene() -> BenchScene:
    """Build the real B1 + Z1 scene on the tile terrain (``--scene b1z1-trimesh``)."""
    return _b1z1_scene("trimesh")


@dataclass(frozen=True)
class BenchConfig:
    """What to time."""

    scene: str = "b1z1-plane"
    """'b1z1-plane', 'b1z1-trimesh', 'stand-in', or a builder 'module:function'."""
    renders: int = 200
    """Timed calls per case (after 20 warm-up calls)."""
    rounds: int = 4
    """Interleaved rounds the timed calls are split into."""
    resolutions: tuple[tuple[int, int], ...] = ((32, 24), (48, 36), (64, 48))
    """Image sizes (width, height) in [pixels]."""
    batch_sizes: tuple[int, ...] = (1, 64)
    """Numbers of simulations for Batch.ray."""
    nthread: int = 0
    """Batch threads (0: all CPUs)."""
    idle_wait: float = 0.0
    """Wait up to this long in [s] for the 1-min load average to drop below 0.5."""
    out_dir: Path = Path(__file__).resolve().parent / "results"
    """Where depth.json and depth.md go."""


class _Case(NamedTuple):
    row: dict
    call: Callable[[], object]
    per_call: int


def _cases(scene: BenchScene, cfg: BenchConfig) -> list[_Case]:
    """One case per camera, resolution and backend, ready to call."""
    model = scene.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    batches = {n: mujoco.batch.Batch(model, n, nthread=cfg.nthread) for n in cfg.batch_sizes}
    for batch in batches.values():
        DepthCamera.bind(batch)
        batch.forward()
    cases = []
    for site in scene.sites:
        for width, height in cfg.resolutions:
            cam = DepthCamera(model, site, DepthCameraConfig(width=width, height=height))
            nray = width * height
            pos = data.site_xpos[cam.site_id].copy()
            vec = (cam.directions @ data.site_xmat[cam.site_id].reshape(3, 3).T).reshape(-1)
            gid, dist = np.empty(nray, np.int32), np.empty(nray)
            cutoff = cam.config.far * 2.0  # >= the far plane's corners

            def cast_only(p=pos, v=vec, g=gid, d=dist, k=nray, c=cutoff) -> None:
                mujoco.mj_multiRay(model, data, p, v, RAYCAST_GROUPS, 1, -1, g, d, None, k, c)

            calls = {
                ("render (mj_multiRay)", 1): lambda c=cam: c.render(model, data),
                ("mj_multiRay call only", 1): cast_only,
            }
            for n, batch in batches.items():
                calls[("render_batch (Batch.ray)", n)] = lambda c=cam, b=batch: c.render_batch(b)
            valid = float(np.mean(cam.render(model, data).depth > 0))
            for (backend, n), call in calls.items():
                row = {"camera": site, "width": width, "height": height, "backend": backend,
                       "nsim": n, "valid_fraction": valid}  # fmt: skip
                cases.append(_Case(row, call, n))
    return cases


def run(build_scene: SceneBuilder, cfg: BenchConfig) -> tuple[list[dict], BenchScene]:
    """Time every camera, resolution and backend of the scene ``build_scene`` makes.

    The cases are timed in ``cfg.rounds`` interleaved rounds, so that load from other
    processes spreads over all of them. CPU time sums over the threads: on a loaded
    machine wall time rises, CPU time much less.
    """
    scene = build_scene()
    cases = _cases(scene, cfg)
    chunks = np.diff(np.linspace(0, cfg.renders, cfg.rounds + 1).round().astype(int))
    wall = [[] for _ in cases]
    cpu = [[] for _ in cases]
    for case in cases:  # warm-up
        for _ in range(20):
            case.call()
    for chunk in chunks:
        for k, case in enumerate(cases):
            for _ in range(chunk):
                c0, t0 = time.process_time(), time.perf_counter()
                case.call()
                wall[k].append(time.perf_counter() - t0)
                cpu[k].append(time.process_time() - c0)
    rows = []
    for case, w, c in zip(cases, wall, cpu, strict=True):
        w_ms, c_ms = 1e3 * np.array(w) / case.per_call, 1e3 * np.array(c) / case.per_call
        row = {**case.row, "median_ms": float(np.median(w_ms)),
               "p90_ms": float(np.percentile(w_ms, 90)), "cpu_median_ms": float(np.median(c_ms)),
               "renders": len(w)}  # fmt: skip
        rows.append(row)
        print(f"{row['camera']:>10} {row['width']}x{row['height']} {row['backend']:<26} "
              f"n={row['nsim']:<3} median {row['median_ms']:.4f} ms  p90 {row['p90_ms']:.4f} "
              f"ms  cpu {row['cpu_median_ms']:.4f} ms", flush=True)  # fmt: skip
    return rows, scene


def _markdown(rows: list[dict], meta: dict) -> str:
    lines = [
        "# Ray-cast depth camera benchmark",
        "",
        f"- command: `{meta['command']}`",
        f"- date: {meta['date']}",
        "- machine: {processor}, {cpu_count} CPUs, {platform}; Python {python}, MuJoCo "
        "{mujoco}, numpy {numpy}; load average (1/5/15 min) {loadavg_1_5_15min_before} "
        "before, {loadavg_1_5_15min_after} after".format(**meta["machine"]),
        f"- scene: {meta['scene']}; {meta['config']['renders']} timed calls per row in "
        f"{meta['config']['rounds']} interleaved rounds; "
        "wall time per image (Batch rows: call time / nsim); CPU: process CPU time per "
        "image summed over threads",
        "",
        "| camera | image | backend | nsim | median [ms] | p90 [ms] | CPU median [ms] | valid px |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['camera']} | {r['width']}x{r['height']} | {r['backend']} | {r['nsim']} "
            f"| {r['median_ms']:.4f} | {r['p90_ms']:.4f} | {r['cpu_median_ms']:.4f} "
            f"| {r['valid_fraction']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.chmod(tmp, 0o644)  # mkstemp makes it private
    os.replace(tmp, path)


def _load_builder(ref: str) -> SceneBuilder:
    named = {
        "stand-in": stand_in_scene,
        "": stand_in_scene,
        "b1z1-plane": b1z1_plane_scene,
        "b1z1-trimesh": b1z1_trimesh_scene,
    }
    if ref in named:
        return named[ref]
    if ":" not in ref:
        raise ValueError(f"scene must be one of {sorted(named)} or 'module:function'; got {ref!r}")
    module, _, func = ref.partition(":")
    return getattr(importlib.import_module(module), func)


def _wait_for_idle(timeout: float) -> None:
    """Sleep until the 1-min load average is below 0.5, for at most ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while os.getloadavg()[0] >= 0.5 and time.monotonic() < deadline:
        time.sleep(5.0)


def main(cfg: BenchConfig) -> None:
    _wait_for_idle(cfg.idle_wait)
    load_before = os.getloadavg()
    rows, scene = run(_load_builder(cfg.scene), cfg)
    meta = {
        "command": shlex.join(sys.orig_argv),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
            "loadavg_1_5_15min_before": [round(x, 2) for x in load_before],
            "loadavg_1_5_15min_after": [round(x, 2) for x in os.getloadavg()],
        },
        "scene": scene.name,
        "config": {**asdict(cfg), "out_dir": str(cfg.out_dir)},
    }
    md = _markdown(rows, meta)
    print("\n" + md)
    stem = "depth" if cfg.scene == "b1z1-plane" else f"depth_{cfg.scene.replace(':', '_')}"
    _write_atomic(cfg.out_dir / f"{stem}.json", json.dumps({**meta, "results": rows}, indent=2))
    _write_atomic(cfg.out_dir / f"{stem}.md", md)


if __name__ == "__main__":
    main(tyro.cli(BenchConfig))
