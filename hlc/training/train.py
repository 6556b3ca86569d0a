"""``hlc train``: concurrent teacher-student PPO (or the two-stage baseline) on a low level."""

from __future__ import annotations

import dataclasses
import json
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import torch

from hlc.algorithms import TeacherStudentConfig, make_train_cfg
from hlc.env import EnvConfig
from hlc.io import atomic_write_json
from hlc.training.run_config import CONFIG_FILE, load_run_config
from robots.validation import check_int, check_seed

Ablation = Literal["none", "no_rec", "non_full_body", "non_phased"]
Method = Literal["concurrent", "two_stage"]


@dataclass(frozen=True)
class TrainConfig:
    """Train the high-level policy (teacher and student) on a low-level backend."""

    env: EnvConfig = field(default_factory=EnvConfig)
    """The environment (backend, number of envs, randomization, rewards)."""
    algo: TeacherStudentConfig = field(default_factory=TeacherStudentConfig)
    """PPO, L_rec and network hyper-parameters."""
    iterations: int = 2601
    """Learning iterations (each: ``algo.num_steps_per_env`` steps of every env); the
    default is the shipped policy's budget (2.0M env-steps, ~59 min on 2 CPUs)."""
    seed: int = 0
    """Seeds torch, the environment and the algorithm (overrides env.seed and algo.seed)."""
    device: str = "cpu"
    """Torch device of the networks (``cpu``, ``cuda``, ``cuda:0``)."""
    ablation: Ablation = "none"
    """One-flag ablations: ``no_rec`` drops L_rec, ``non_full_body`` locks base height and
    pitch in the low level, ``non_phased`` trains one end-to-end policy emitting the 12 leg
    joint targets and the gripper pose (the ``non_phased`` backend: joint PD + arm IK)."""
    method: Method = "concurrent"
    """``concurrent`` teacher-student PPO, or ``two_stage`` (teacher PPO, then rsl-rl
    Distillation of the student; ``iterations`` each)."""
    log_root: Path = Path("runs")
    """Runs are written to ``log_root/<run_name or timestamp>``."""
    run_name: str = ""
    """Run folder name (default: a timestamp)."""
    save_interval: int = 25
    """Checkpoint every this many iterations (atomically; ``latest.pt`` too)."""
    resume: Path | None = None
    """A run folder (its ``latest.pt``) or checkpoint to continue: iterations and logs go on,
    with the run's saved env/algo config and seed (other options from the command line)."""
    init_checkpoint: Path | None = None
    """Start a new run from this checkpoint's networks and normalizers (actor with both
    encoders, critic), not its optimizer state or iteration count: e.g. fine-tune a policy
    trained on the ``kinematic`` backend on ``--env.backend rl``. The observation layout
    must match (it does across the 9-D-command backends)."""
    progress: bool = True
    """Show the progress bar."""

    def __post_init__(self) -> None:
        check_int("iterations", self.iterations, 1, 10_000_000)
        check_seed("seed", self.seed)
        check_int("save_interval", self.save_interval, 1, 10_000_000)
        if not (self.device == "cpu" or self.device.startswith("cuda")):
            raise ValueError(f"device must be 'cpu' or 'cuda[:N]'; got {self.device!r}")
        if self.resume is not None and not Path(self.resume).exists():
            raise ValueError(f"resume: {self.resume} does not exist")
        if self.init_checkpoint is not None:
            if self.resume is not None:
                raise ValueError("init_checkpoint and resume exclude each other")
            if self.method != "concurrent":
                raise ValueError("init_checkpoint applies to method 'concurrent' only")
            if not Path(self.init_checkpoint).is_file():
                raise ValueError(f"init_checkpoint: no checkpoint file at {self.init_checkpoint}")
        if self.method == "two_stage" and self.ablation == "no_rec":
            raise ValueError("ablation 'no_rec' applies to method 'concurrent' only")

    def resolved(self) -> TrainConfig:
        """Return the config with the seed and the ablation written into env and algo."""
        env = dataclasses.replace(
            self.env,
            seed=self.seed,
            non_full_body=self.env.non_full_body or self.ablation == "non_full_body",
            backend="non_phased" if self.ablation == "non_phased" else self.env.backend,
        )
        algo = dataclasses.replace(
            self.algo,
            seed=self.seed,
            save_interval=self.save_interval,
            use_rec_loss=self.algo.use_rec_loss and self.ablation != "no_rec",
        )
        return dataclasses.replace(self, env=env, algo=algo)


def _jsonable(obj):
    if dataclasses.is_dataclass(obj):
        return {f.name: _jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [_jsonable(x) for x in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


def machine() -> dict:
    """Return a short description of the machine, for run records."""
    import os

    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "torch": torch.__version__,
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
    }


def _run_dir(cfg: TrainConfig) -> Path:
    if cfg.resume is not None:
        p = Path(cfg.resume)
        return p if p.is_dir() else p.parent
    name = cfg.run_name or time.strftime("%Y%m%d-%H%M%S")
    return Path(cfg.log_root) / name


def _checkpoint(resume: Path) -> Path:
    p = Path(resume)
    if p.is_dir():
        p = p / "latest.pt"
    if not p.is_file():
        raise ValueError(f"resume: no checkpoint at {p}")
    return p


def make_env(env_cfg: EnvConfig, device: str = "cpu", **kwargs):
    """Build the environment, over ``env_cfg.workers`` processes if > 1.

    The env's tensors stay on the CPU (simulation is there); the runner moves them to
    ``device``.
    """
    if env_cfg.workers > 1:
        from hlc.env.subproc_env import SubprocLocoManipEnv

        return SubprocLocoManipEnv(env_cfg, device="cpu", **kwargs)
    from hlc.env import LocoManipEnv

    return LocoManipEnv(env_cfg, device="cpu", **kwargs)


def init_from(runner, checkpoint: Path, device: str = "cpu") -> None:
    """Load ``checkpoint``'s actor (encoders, policy, normalizer) and critic into ``runner``.

    The optimizers and the iteration count stay fresh (a new run, not a resume); a
    checkpoint of another observation layout is refused (:meth:`HlcRunner.load`).
    """
    runner.load(
        str(checkpoint),
        load_cfg={"actor": True, "critic": True, "optimizer": False, "iteration": False},
        map_location=device,
    )
    runner.current_learning_iteration = 0


def run_train(cfg: TrainConfig, argv: list[str] | None = None) -> dict:
    """Train; returns a summary (run folder, checkpoint, wall time, last success rate)."""
    run_dir = _run_dir(cfg)
    if cfg.resume is not None:
        if not (run_dir / CONFIG_FILE).is_file():
            raise ValueError(f"resume: no {CONFIG_FILE} in {run_dir}")
        env, algo, saved = load_run_config(run_dir)
        conf = saved["config"]
        cfg = dataclasses.replace(
            cfg,
            env=env,
            algo=algo,
            seed=conf["seed"],
            method=conf["method"],
            ablation=conf["ablation"],
        )
    cfg = cfg.resolved()
    if cfg.resume is None and (run_dir / CONFIG_FILE).exists():
        raise ValueError(f"run_name: {run_dir} already holds a run; pick another name or --resume")
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    command = "hlc train " + " ".join(sys.argv[1:] if argv is None else argv)
    record = {"command": command, "config": _jsonable(cfg), "machine": machine()}
    if cfg.resume is not None:
        old = json.loads((run_dir / CONFIG_FILE).read_text())
        record["resumed"] = old.get("resumed", []) + [command]
        record["command"] = old["command"]
    atomic_write_json(run_dir / CONFIG_FILE, record)

    if cfg.method == "two_stage":
        from hlc.algorithms.two_stage import run_two_stage

        def env_for(fraction: float):
            return make_env(dataclasses.replace(cfg.env, teacher_fraction=fraction), cfg.device)

        t0 = time.time()
        result = run_two_stage(
            env_for, cfg.algo, cfg.iterations, cfg.iterations, str(run_dir), cfg.device, log=True
        )
        summary = {
            "run_dir": str(run_dir),
            "checkpoint": result.student_checkpoint,
            "teacher_checkpoint": result.teacher_checkpoint,
            "wall_time_s": time.time() - t0,
        }
    else:
        from hlc.training.runner import HlcRunner

        env = make_env(cfg.env, device=cfg.device)
        runner = HlcRunner(env, make_train_cfg(cfg.algo), str(run_dir), cfg.device, cfg.progress)
        if cfg.resume is not None:
            runner.load(str(_checkpoint(cfg.resume)), map_location=cfg.device)
        elif cfg.init_checkpoint is not None:
            init_from(runner, Path(cfg.init_checkpoint), cfg.device)
        runner.learn(cfg.iterations)
        history = runner.logger.history
        summary = {
            "run_dir": str(run_dir),
            "checkpoint": str(run_dir / "latest.pt"),
            "iterations_done": runner.current_learning_iteration,
            "wall_time_s": runner.wall_time,
            "final": history[-1] if history else None,
        }
    atomic_write_json(run_dir / "summary.json", summary)
    return summary
