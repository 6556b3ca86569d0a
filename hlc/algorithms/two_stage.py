"""Two-stage baseline: PPO teacher on every env, then rsl-rl Distillation of the student."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import NamedTuple

import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import DistillationRunner, OnPolicyRunner

from hlc.algorithms.config import TeacherStudentConfig, actor_cfg, make_train_cfg, obs_groups
from hlc.algorithms.teacher_student_actor import TeacherStudentActor


class TwoStageTrainCfgs(NamedTuple):
    """rsl-rl train_cfgs of both stages."""

    teacher: dict
    """Stage 1: rsl-rl PPO, actor in mode "teacher" (role ignored: every row is a teacher row)."""
    student: dict
    """Stage 2: rsl-rl Distillation, student actor in mode "student", teacher as in stage 1."""


class TwoStageResult(NamedTuple):
    """Checkpoints written by :func:`run_two_stage`."""

    teacher_checkpoint: str
    """Stage-1 checkpoint (rsl-rl PPO format)."""
    student_checkpoint: str
    """Stage-2 checkpoint (rsl-rl Distillation format: student and teacher state dicts)."""


def two_stage_train_cfgs(cfg: TeacherStudentConfig) -> TwoStageTrainCfgs:
    """Return the train_cfgs of both stages, built from the same hyper-parameters."""
    teacher = make_train_cfg(cfg)
    ppo = teacher["algorithm"]
    for key in list(ppo):
        if key.startswith("rec_") or key in ("use_rec_loss", "normalize_advantage_per_group"):
            del ppo[key]
    ppo["class_name"] = "rsl_rl.algorithms:PPO"
    teacher["actor"] = actor_cfg(cfg, "teacher")

    groups = obs_groups(cfg)
    student_groups = {k: v for k, v in groups.items() if k not in ("actor", "critic")}
    student_groups["student"] = list(groups["actor"])
    student_groups["teacher"] = list(groups["actor"])
    student = {
        "seed": cfg.seed,
        "num_steps_per_env": cfg.num_steps_per_env,
        "save_interval": cfg.save_interval,
        "logger": cfg.logger,
        "obs_groups": student_groups,
        "algorithm": {
            "class_name": "rsl_rl.algorithms:Distillation",
            "num_learning_epochs": cfg.distill_num_learning_epochs,
            "gradient_length": cfg.distill_gradient_length or cfg.num_steps_per_env,
            "learning_rate": cfg.distill_learning_rate,
            "max_grad_norm": cfg.distill_max_grad_norm,
            "loss_type": cfg.distill_loss_type,
        },
        "student": actor_cfg(cfg, "student"),
        "teacher": actor_cfg(cfg, "teacher"),
    }
    return TwoStageTrainCfgs(teacher, student)


def init_student_from_teacher(student: TeacherStudentActor, teacher: TeacherStudentActor) -> None:
    """Copy the shared policy MLP, the normalizer and the action std from teacher to student.

    The student's policy starts from the teacher's parameters (SPEC "Networks"); its encoder
    keeps its own initialization.
    """
    student.mlp.load_state_dict(teacher.mlp.state_dict())
    student.obs_normalizer.load_state_dict(teacher.obs_normalizer.state_dict())
    if student.distribution is not None and teacher.distribution is not None:
        student.distribution.load_state_dict(teacher.distribution.state_dict())


def run_two_stage(
    make_env: Callable[[float], VecEnv],
    cfg: TeacherStudentConfig,
    teacher_iterations: int,
    student_iterations: int,
    out_dir: str,
    device: str = "cpu",
    log: bool = False,
    runner_class: type[OnPolicyRunner] = OnPolicyRunner,
    distillation_runner_class: type[OnPolicyRunner] = DistillationRunner,
) -> TwoStageResult:
    """Train the two-stage baseline and write both checkpoints under ``out_dir``.

    Args:
        make_env: Builds the env for a teacher fraction: stage 1 calls ``make_env(1.0)``
            (every env a teacher env), stage 2 ``make_env(0.0)`` (every env renders points).
        cfg: Hyper-parameters (seeded with ``cfg.seed`` before each stage).
        teacher_iterations: PPO iterations of stage 1.
        student_iterations: Distillation iterations of stage 2.
        out_dir: Folder of the checkpoints (and of the TensorBoard logs if ``log``).
        device: Torch device.
        log: Write rsl-rl logs and periodic checkpoints under ``out_dir/teacher|student``.
        runner_class: Runner of stage 1 (an ``OnPolicyRunner`` subclass, e.g. with a
            progress bar); constructed as ``runner_class(env, train_cfg, log_dir, device)``.
        distillation_runner_class: Runner of stage 2 (rsl-rl's ``DistillationRunner`` or a
            subclass with the same constructor).

    The two final checkpoints are written atomically (temporary file, then rename).
    """
    if teacher_iterations < 1 or student_iterations < 1:
        raise ValueError(
            "teacher_iterations and student_iterations must be >= 1, "
            f"got {teacher_iterations}, {student_iterations}"
        )
    os.makedirs(out_dir, exist_ok=True)
    cfgs = two_stage_train_cfgs(cfg)

    torch.manual_seed(cfg.seed)
    teacher_env = make_env(1.0)
    teacher_log = os.path.join(out_dir, "teacher") if log else None
    runner = runner_class(teacher_env, cfgs.teacher, teacher_log, device)
    runner.learn(teacher_iterations)
    teacher_ckpt = _save_atomic(runner, os.path.join(out_dir, "teacher.pt"))

    torch.manual_seed(cfg.seed)
    student_env = make_env(0.0)
    student_log = os.path.join(out_dir, "student") if log else None
    distill = distillation_runner_class(student_env, cfgs.student, student_log, device)
    distill.load(teacher_ckpt, map_location=device)
    init_student_from_teacher(distill.alg.get_policy(), distill.alg.teacher)  # type: ignore[arg-type]
    distill.learn(student_iterations)
    student_ckpt = _save_atomic(distill, os.path.join(out_dir, "student.pt"))
    return TwoStageResult(teacher_ckpt, student_ckpt)


def _save_atomic(runner: OnPolicyRunner, path: str) -> str:
    """Save the runner's checkpoint to a temporary file, then rename it to ``path``."""
    tmp = os.path.join(os.path.dirname(path), f".{os.path.basename(path)}.tmp{os.getpid()}")
    runner.save(tmp)
    os.replace(tmp, path)
    return path
