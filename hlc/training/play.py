"""``hlc play``: run one episode of a policy and write it as MP4/GIF (or show the viewer)."""

from __future__ import annotations

import dataclasses
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
import torch

from hlc.env.config import Backend
from hlc.io import atomic_write_bytes
from robots.validation import check_int, check_seed


@dataclass(frozen=True)
class PlayConfig:
    """Render one episode offscreen (EGL/OSMesa work headless) or open the MuJoCo viewer."""

    checkpoint: Path = Path("hlc/assets/policy/latest.pt")
    """Checkpoint next to its run's ``config.json``."""
    out: Path = Path("play.mp4")
    """Video file: ``.mp4`` or ``.gif``."""
    backend: Backend | None = None
    """Low level (default: the one the policy was trained on)."""
    role: Literal["student", "teacher"] = "student"
    """Which policy acts."""
    seed: int = 0
    """Seeds the episode."""
    steps: int = 100
    """High-level steps at most (the episode may end sooner)."""
    width: int = 480
    """Frame width in pixels."""
    height: int = 360
    """Frame height in pixels."""
    frames_per_step: int = 5
    """Frames rendered per high-level step (physics advances in slices between them)."""
    viewer: bool = False
    """Open the interactive MuJoCo viewer instead of writing a file (needs a display)."""

    def __post_init__(self) -> None:
        if not Path(self.checkpoint).is_file():
            raise ValueError(f"checkpoint: no file at {self.checkpoint}")
        if Path(self.out).suffix.lower() not in (".mp4", ".gif"):
            raise ValueError(f"out must end in .mp4 or .gif; got {self.out}")
        check_seed("seed", self.seed)
        check_int("steps", self.steps, 1, 100_000)
        check_int("width", self.width, 16, 4096)
        check_int("height", self.height, 16, 4096)
        check_int("frames_per_step", self.frames_per_step, 1, 100)
        if self.viewer and not os.environ.get("DISPLAY"):
            raise ValueError("viewer: no display here (DISPLAY is unset); write a video instead")


def _camera(data: mujoco.MjData, base_pos: np.ndarray) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = base_pos + np.array([0.4, 0.0, -0.1])
    cam.distance, cam.azimuth, cam.elevation = 2.6, 135.0, -25.0
    return cam


def run_play(cfg: PlayConfig, argv: list[str] | None = None) -> dict:
    """Play one episode; returns where the video went and how the episode ended."""
    from hlc.training.evaluate import load_policy, load_run_config
    from hlc.training.train import make_env

    env_cfg, algo, _ = load_run_config(cfg.checkpoint)
    env_cfg = dataclasses.replace(
        env_cfg,
        num_envs=1,
        workers=1,
        seed=cfg.seed,
        backend=cfg.backend or env_cfg.backend,
        teacher_fraction=1.0 if cfg.role == "teacher" else 0.0,
        episode_steps=min(cfg.steps, env_cfg.episode_steps),
    )
    env = make_env(env_cfg)
    policy = load_policy(cfg.checkpoint, env, algo)
    slot = env.slots[0]
    if cfg.viewer:
        from mujoco import viewer as mj_viewer

        with mj_viewer.launch_passive(slot.model, slot.data) as view:
            obs = env.get_observations()
            while view.is_running():
                with torch.inference_mode():
                    obs, _, done, _ = env.step(policy(obs))
                if bool(done[0]):
                    break
                view.sync()
        return {"viewer": True, "episode": env.last_episodes}
    renderer = mujoco.Renderer(slot.model, cfg.height, cfg.width)
    frames: list[np.ndarray] = []

    def grab(i: int, s) -> None:
        pos, _ = s.backend.base_pose(s.data)
        renderer.update_scene(s.data, _camera(s.data, pos))
        frames.append(renderer.render().copy())

    env.frame_hook, env.frame_slices = grab, cfg.frames_per_step
    obs = env.get_observations()
    episode: dict | None = None
    for _ in range(cfg.steps):
        with torch.inference_mode():
            obs, _, done, _ = env.step(policy(obs))
        if bool(done[0]):
            episode = env.last_episodes[0]
            break
    renderer.close()
    _write_video(frames, Path(cfg.out), fps=cfg.frames_per_step / env_cfg.control_dt)
    return {"out": str(cfg.out), "frames": len(frames), "episode": episode, "command": sys.argv}


def _write_video(frames: list[np.ndarray], path: Path, fps: float) -> None:
    import io

    import imageio.v3 as iio

    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        buf = io.BytesIO()
        iio.imwrite(buf, np.stack(frames), extension=".gif", duration=1000 / fps, loop=0)
        atomic_write_bytes(path, buf.getvalue())
        return
    import imageio.v2 as iio2

    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.mp4")
    with iio2.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", macro_block_size=8) as w:
        for f in frames:
            w.append_data(f)
    os.replace(tmp, path)
