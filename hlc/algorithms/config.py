"""Hyper-parameters of concurrent teacher-student PPO and their rsl-rl ``train_cfg`` form."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Literal

from hlc.algorithms.ppo_params import check_ppo_params, ppo_algorithm_cfg

ALGORITHM_CLASS = "hlc.algorithms.teacher_student_ppo:TeacherStudentPPO"
"""Qualified name of the algorithm, as rsl-rl's ``resolve_callable`` reads it."""

ACTOR_CLASS = "hlc.algorithms.teacher_student_actor:TeacherStudentActor"
"""Qualified name of the actor model."""

CRITIC_CLASS = "rsl_rl.models:MLPModel"
"""Qualified name of the critic model (rsl-rl's MLP on the asymmetric critic observations)."""


@dataclass(frozen=True)
class TeacherStudentConfig:
    """Every hyper-parameter of concurrent teacher-student PPO (validated on construction).

    The teacher fraction belongs to the environment (``env.teacher_fraction``): the algorithm
    reads each row's group from the ``role`` observation.
    """

    seed: int = 0
    """Seed the caller passes to ``torch.manual_seed`` before building the runner."""
    num_steps_per_env: int = 24
    """Rollout length per environment and iteration [high-level steps]."""
    save_interval: int = 50
    """Checkpoint every this many iterations (rsl-rl runner)."""
    logger: str = "tensorboard"
    """rsl-rl log writer name."""

    # Observation group names (routed by name, dimensions read from the observations).
    proprio_group: str = "proprio"
    """Proprioception group: input of the shared policy MLP and of the critic."""
    teacher_groups: tuple[str, ...] = ("privileged", "shape_latent")
    """Groups the teacher encoder reads, concatenated in this order (also read by the critic)."""
    points_group: str = "points"
    """Student point cloud group, shape (N, K, 3) in the robot frame [m]."""
    points_mask_group: str = "points_mask"
    """Validity mask of the point cloud, shape (N, K), 1 = valid."""
    role_group: str = "role"
    """Group marking each env's group, shape (N, 1): 0 teacher, 1 student."""

    # Networks.
    policy_hidden_dims: tuple[int, ...] = (128, 128, 128)
    """Hidden layers of the shared policy MLP (input: [proprio, latent])."""
    activation: str = "elu"
    """Activation of every MLP (rsl-rl name)."""
    latent_dim: int = 32
    """Dimension of the encoders' latent l."""
    teacher_encoder_hidden_dims: tuple[int, ...] = (128, 64)
    """Hidden layers of the teacher encoder MLP."""
    student_point_dims: tuple[int, ...] = (32, 64)
    """Widths of the student PointNet's shared per-point MLP (last entry: pooled feature size)."""
    student_head_dims: tuple[int, ...] = (64,)
    """Hidden layers of the student encoder's MLP after the max-pool."""
    student_uses_proprio: bool = False
    """Whether the student encoder's head also reads the (normalized) proprioception."""
    obs_normalization: bool = True
    """Empirical normalization of the policy's proprioception input."""
    critic_hidden_dims: tuple[int, ...] = (128, 128, 128)
    """Hidden layers of the critic MLP."""
    critic_obs_normalization: bool = True
    """Empirical normalization of the critic's inputs."""
    init_std: float = 0.5
    """Initial standard deviation of the Gaussian action distribution."""

    # PPO.
    learning_rate: float = 5e-4
    """Adam learning rate of the PPO update (reference: 5e-4)."""
    schedule: Literal["adaptive", "fixed"] = "adaptive"
    """Learning-rate schedule: rsl-rl's KL-adaptive one, or fixed."""
    desired_kl: float = 0.01
    """Target KL divergence of the adaptive schedule."""
    num_learning_epochs: int = 5
    """PPO epochs over each rollout."""
    num_mini_batches: int = 4
    """PPO mini-batches per epoch."""
    clip_param: float = 0.2
    """PPO clip range of the probability ratio (and of the value function)."""
    gamma: float = 0.99
    """Discount factor."""
    lam: float = 0.95
    """GAE lambda."""
    value_loss_coef: float = 1.0
    """Weight of the value loss."""
    entropy_coef: float = 0.005
    """Weight of the entropy bonus."""
    max_grad_norm: float = 1.0
    """Gradient-norm clip of the PPO update."""
    use_clipped_value_loss: bool = True
    """Clip the value loss like rsl-rl's PPO."""
    normalize_advantage_per_group: bool = True
    """Normalize advantages within each group (else over the whole rollout, as rsl-rl does)."""

    # Latent reconstruction.
    use_rec_loss: bool = True
    """Ablation switch: False drops L_rec (the student encoder then learns through PPO only)."""
    rec_learning_rate: float = 5e-4
    """Adam learning rate of the student encoder's L_rec step."""
    rec_num_epochs: int = 2
    """Epochs of the L_rec step over each rollout."""
    rec_num_mini_batches: int = 4
    """Mini-batches per L_rec epoch."""
    rec_rows: Literal["student", "all"] = "student"
    """Rows L_rec averages over: the student group's only, or all rows (needs points everywhere)."""

    # Two-stage baseline, stage 2 (rsl-rl Distillation).
    distill_learning_rate: float = 1e-3
    """Adam learning rate of the student's behaviour cloning."""
    distill_num_learning_epochs: int = 1
    """Distillation epochs over each rollout."""
    distill_gradient_length: int = 0
    """Rollout steps accumulated per gradient step (0: num_steps_per_env); must divide
    distill_num_learning_epochs * num_steps_per_env."""
    distill_loss_type: Literal["mse", "huber"] = "mse"
    """Behaviour-cloning loss."""
    distill_max_grad_norm: float = 1.0
    """Gradient-norm clip of the distillation step."""

    def __post_init__(self) -> None:
        """Validate every field; raise ``ValueError`` naming the first bad one."""
        positive_ints = (
            "num_steps_per_env",
            "save_interval",
            "latent_dim",
            "rec_num_epochs",
            "rec_num_mini_batches",
            "distill_num_learning_epochs",
        )
        for name in positive_ints:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        dims = (
            "policy_hidden_dims",
            "teacher_encoder_hidden_dims",
            "student_point_dims",
            "student_head_dims",
            "critic_hidden_dims",
        )
        for name in dims:
            value = getattr(self, name)
            if len(value) == 0 or any(not isinstance(d, int) or d < 1 for d in value):
                raise ValueError(
                    f"{name} must be a non-empty tuple of positive integers, got {value!r}"
                )
        positive_floats = (
            "init_std",
            "rec_learning_rate",
            "distill_learning_rate",
            "distill_max_grad_norm",
        )
        for name in positive_floats:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        check_ppo_params(self)
        if self.rec_rows not in ("student", "all"):
            raise ValueError(f"rec_rows must be 'student' or 'all', got {self.rec_rows!r}")
        if self.distill_loss_type not in ("mse", "huber"):
            raise ValueError(
                f"distill_loss_type must be 'mse' or 'huber', got {self.distill_loss_type!r}"
            )
        steps = self.distill_num_learning_epochs * self.num_steps_per_env
        g = self.distill_gradient_length
        if not isinstance(g, int) or g < 0 or (g > 0 and steps % g != 0):
            raise ValueError(
                f"distill_gradient_length must be 0 or a positive divisor of {steps} "
                f"(distill_num_learning_epochs * num_steps_per_env), got {g!r}"
            )
        if len(self.teacher_groups) == 0:
            raise ValueError("teacher_groups must name at least one observation group")
        names = [
            self.proprio_group,
            *self.teacher_groups,
            self.points_group,
            self.points_mask_group,
            self.role_group,
        ]
        if len(set(names)) != len(names):
            raise ValueError(f"observation group names must be distinct, got {names}")

    def to_dict(self) -> dict:
        """Return the fields as a plain dict (tuples kept), e.g. to save the resolved config."""
        return asdict(self)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Return the names of all fields."""
        return tuple(f.name for f in fields(cls))


def obs_groups(cfg: TeacherStudentConfig) -> dict[str, list[str]]:
    """Return rsl-rl's ``obs_groups`` for concurrent teacher-student PPO.

    Sets: ``actor`` (policy MLP input), ``teacher_encoder``, ``student_points``,
    ``student_points_mask``, ``role`` (read by :class:`TeacherStudentActor`), and ``critic``
    (asymmetric: proprioception plus the teacher's groups).
    """
    return {
        "actor": [cfg.proprio_group],
        "teacher_encoder": list(cfg.teacher_groups),
        "student_points": [cfg.points_group],
        "student_points_mask": [cfg.points_mask_group],
        "role": [cfg.role_group],
        "critic": [cfg.proprio_group, *cfg.teacher_groups],
    }


def actor_cfg(cfg: TeacherStudentConfig, mode: str = "mixed") -> dict:
    """Return the ``actor`` section of the train_cfg (``mode``: mixed, teacher or student)."""
    return {
        "class_name": ACTOR_CLASS,
        "mode": mode,
        "hidden_dims": list(cfg.policy_hidden_dims),
        "activation": cfg.activation,
        "obs_normalization": cfg.obs_normalization,
        "latent_dim": cfg.latent_dim,
        "teacher_encoder_hidden_dims": list(cfg.teacher_encoder_hidden_dims),
        "student_point_dims": list(cfg.student_point_dims),
        "student_head_dims": list(cfg.student_head_dims),
        "student_uses_proprio": cfg.student_uses_proprio,
        "distribution_cfg": {
            "class_name": "rsl_rl.modules.distribution:GaussianDistribution",
            "init_std": cfg.init_std,
            "std_type": "scalar",
        },
    }


def make_train_cfg(cfg: TeacherStudentConfig) -> dict:
    """Return rsl-rl's ``train_cfg`` dict for ``OnPolicyRunner`` with :class:`TeacherStudentPPO`."""
    return {
        "seed": cfg.seed,
        "num_steps_per_env": cfg.num_steps_per_env,
        "save_interval": cfg.save_interval,
        "logger": cfg.logger,
        "obs_groups": obs_groups(cfg),
        "algorithm": ppo_algorithm_cfg(
            cfg,
            ALGORITHM_CLASS,
            use_clipped_value_loss=cfg.use_clipped_value_loss,
            normalize_advantage_per_group=cfg.normalize_advantage_per_group,
            use_rec_loss=cfg.use_rec_loss,
            rec_learning_rate=cfg.rec_learning_rate,
            rec_num_epochs=cfg.rec_num_epochs,
            rec_num_mini_batches=cfg.rec_num_mini_batches,
            rec_rows=cfg.rec_rows,
        ),
        "actor": actor_cfg(cfg, "mixed"),
        "critic": {
            "class_name": CRITIC_CLASS,
            "hidden_dims": list(cfg.critic_hidden_dims),
            "activation": cfg.activation,
            "obs_normalization": cfg.critic_obs_normalization,
        },
    }
