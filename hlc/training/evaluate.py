"""``hlc eval``: run a trained policy on a seeded episode protocol and write the tables."""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import torch

from hlc.algorithms import TeacherStudentConfig, make_train_cfg
from hlc.env.config import QP_PHYSICS_DT, QP_PHYSICS_DT_RANGE, Backend
from hlc.evaluation import EvalProtocol, EvalSampler, write_report
from hlc.training.run_config import load_run_config
from hlc.training.train import CONFIG_FILE, machine, make_env
from robots.validation import check_int, check_range
from wbc_qp.solvers._proxsuite import BUILD as PROXSUITE_BUILD

Role = Literal["student", "teacher"]


@dataclass(frozen=True)
class EvalConfig:
    """Evaluate a checkpoint: success by category, table height, start distance, terrain."""

    checkpoint: Path = Path("hlc/assets/policy/latest.pt")
    """A checkpoint (``model_<it>.pt`` / ``latest.pt``) next to its run's ``config.json``."""
    protocol: EvalProtocol = field(default_factory=EvalProtocol)
    """Which episodes: per category, terrains, start distances, table heights, seed."""
    backend: Backend | None = None
    """Low level to evaluate on (default: the one the policy was trained on)."""
    lowlevel_checkpoint: str = ""
    """Learned low-level policy for ``--backend rl`` / ``qp+rl`` (default: the shipped one)."""
    qp_decimation: int | None = None
    """``--backend qp``: the QP every this many physics steps (1-4; default: the run's)."""
    qp_physics_dt: float | None = None
    """``--backend qp``: the physics step in [s] (0.001-0.005; default: the run's)."""
    command_time_constant: float | None = None
    """The command filter's time constant in [s] (``EnvConfig.command_time_constant``;
    0: off; default: the run's)."""
    role: Role = "student"
    """Which policy acts: the deployable ``student`` (cameras) or the ``teacher``."""
    num_envs: int = 8
    """Parallel simulations."""
    workers: int = 2
    """Processes the simulations are split over (one per core)."""
    out: Path = Path("eval")
    """Output folder: ``eval.json``, ``eval.md``, ``eval_height.png``."""
    name: str = "eval"
    """File stem of the outputs."""
    run_to_budget: bool = False
    """Keep episodes running after success (so "lifted and held" can still happen)."""
    in_distribution: bool = False
    """Evaluate on the training run's own object instances (the scene pool its seed
    builds). By default the objects are held out: instances no training pool contains."""
    device: str = "cpu"
    """Torch device."""

    def __post_init__(self) -> None:
        if not Path(self.checkpoint).is_file():
            raise ValueError(f"checkpoint: no file at {self.checkpoint}")
        if not (Path(self.checkpoint).parent / CONFIG_FILE).is_file():
            raise ValueError(f"checkpoint: no {CONFIG_FILE} next to {self.checkpoint}")
        check_int("num_envs", self.num_envs, 1, 4096)
        check_int("workers", self.workers, 1, 256)
        if self.qp_decimation is not None:
            check_int("qp_decimation", self.qp_decimation, 1, 4)
        if self.qp_physics_dt is not None:
            check_range("qp_physics_dt", self.qp_physics_dt, *QP_PHYSICS_DT_RANGE)
        if self.command_time_constant is not None:
            check_range("command_time_constant", self.command_time_constant, 0.0, 5.0)


def load_policy(checkpoint: Path, env, algo: TeacherStudentConfig, device: str = "cpu"):
    """Return the checkpoint's actor, in eval mode, built for ``env``'s observations."""
    from hlc.training.runner import HlcRunner

    train_cfg = make_train_cfg(algo)
    runner = HlcRunner(env, train_cfg, None, device, progress=False)
    runner.load(str(checkpoint), map_location=device)
    return runner.get_inference_policy(device)


def run_eval(cfg: EvalConfig, argv: list[str] | None = None) -> dict:
    """Run the protocol; write and return the report."""
    env_cfg, algo, record = load_run_config(cfg.checkpoint)
    trained_backend = env_cfg.backend
    backend = cfg.backend or env_cfg.backend
    env_cfg = dataclasses.replace(
        env_cfg,
        num_envs=cfg.num_envs,
        workers=min(cfg.workers, cfg.num_envs),
        backend=backend,
        lowlevel_checkpoint=cfg.lowlevel_checkpoint or env_cfg.lowlevel_checkpoint,
        qp_decimation=cfg.qp_decimation or (env_cfg.qp_decimation if backend == "qp" else 1),
        qp_physics_dt=cfg.qp_physics_dt
        or (env_cfg.qp_physics_dt if backend == "qp" else QP_PHYSICS_DT),
        teacher_fraction=1.0 if cfg.role == "teacher" else 0.0,
        terrains=tuple(dict.fromkeys(env_cfg.terrains + cfg.protocol.terrains)),
        categories=tuple(dict.fromkeys(env_cfg.categories + cfg.protocol.categories)),
        pool_size=max(env_cfg.pool_size, len(cfg.protocol.terrains) * len(cfg.protocol.categories)),
        objects="train" if cfg.in_distribution else "held_out",
    )
    if cfg.command_time_constant is not None:
        env_cfg = dataclasses.replace(env_cfg, command_time_constant=cfg.command_time_constant)
    sampler = EvalSampler(cfg.protocol)
    t0 = time.time()
    env = make_env(
        env_cfg,
        device=cfg.device,
        sampler=sampler,
        terminate_on_success=not cfg.run_to_budget,
    )
    policy = load_policy(cfg.checkpoint, env, algo, cfg.device)
    records: dict[int, dict] = {}
    obs = env.get_observations()
    total = cfg.protocol.num_episodes
    with torch.inference_mode():
        while len(records) < total:
            obs, _, _, _ = env.step(policy(obs))
            for e in env.last_episodes:
                if e["tag"] >= 0:
                    records[e["tag"]] = e
    episodes = [records[k] for k in sorted(records)]
    header = {
        "title": f"hlc eval: {cfg.role} on the {env_cfg.backend} backend",
        "command": "hlc eval " + " ".join(sys.argv[1:] if argv is None else argv),
        "checkpoint": str(cfg.checkpoint),
        "trained_with": " ; then ".join([record.get("command", "?"), *record.get("resumed", [])]),
        "trained_backend": trained_backend,
        "backend": env_cfg.backend,
        **(
            {"qp_decimation": env_cfg.qp_decimation, "qp_physics_dt": env_cfg.qp_physics_dt}
            if env_cfg.backend == "qp"
            else {}
        ),
        "proxsuite_build": PROXSUITE_BUILD,
        "role": cfg.role,
        "episodes": total,
        "protocol": dataclasses.asdict(cfg.protocol),
        "objects": env_cfg.objects,
        "success_displacement_m": env_cfg.success_displacement,
        "success_hold_s": env_cfg.success_hold,
        "wall_time_s": round(time.time() - t0, 1),
        "machine": machine(),
    }
    return write_report(episodes, cfg.out, header, cfg.name)
