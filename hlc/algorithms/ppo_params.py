"""The PPO hyper-parameters our rsl-rl configs share: their checks and their rsl-rl form.

:class:`~hlc.algorithms.config.TeacherStudentConfig` (the high level) and
:class:`~hlc.locomotion.finetune.PPOFinetuneConfig` (the RL low level's PPO fine-tuning)
each declare these fields with their own defaults; both validate them with
:func:`check_ppo_params` and pass them to rsl-rl's ``algorithm`` section with
:func:`ppo_algorithm_cfg`.
"""

from __future__ import annotations

import math
from typing import Any

PPO_FIELDS: tuple[str, ...] = (
    "learning_rate",
    "schedule",
    "desired_kl",
    "num_learning_epochs",
    "num_mini_batches",
    "clip_param",
    "gamma",
    "lam",
    "value_loss_coef",
    "entropy_coef",
    "max_grad_norm",
)
"""Fields of rsl-rl's ``PPO`` arguments, under the names it takes them."""


def check_ppo_params(cfg: Any) -> None:
    """Raise ``ValueError`` naming the first of ``cfg``'s :data:`PPO_FIELDS` that is bad."""
    for name in ("num_learning_epochs", "num_mini_batches"):
        value = getattr(cfg, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    for name in ("learning_rate", "desired_kl", "clip_param", "max_grad_norm"):
        value = getattr(cfg, name)
        if not (_real(value) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    for name in ("gamma", "lam"):
        value = getattr(cfg, name)
        if not (_real(value) and 0.0 <= value <= 1.0):
            raise ValueError(f"{name} must be in [0, 1], got {value!r}")
    for name in ("value_loss_coef", "entropy_coef"):
        value = getattr(cfg, name)
        if not (_real(value) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    if cfg.schedule not in ("adaptive", "fixed"):
        raise ValueError(f"schedule must be 'adaptive' or 'fixed', got {cfg.schedule!r}")


def ppo_algorithm_cfg(cfg: Any, class_name: str, **extra: Any) -> dict[str, Any]:
    """Return rsl-rl's ``algorithm`` section: ``class_name``, ``cfg``'s PPO fields, ``extra``."""
    return {"class_name": class_name, **{name: getattr(cfg, name) for name in PPO_FIELDS}, **extra}


def _real(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)
