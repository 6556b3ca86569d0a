"""The teacher-student actor: two encoders feeding one shared policy MLP."""

from __future__ import annotations

import torch
import torch.nn as nn
from rsl_rl.models import MLPModel
from rsl_rl.modules import HiddenState
from tensordict import TensorDict

from hlc.algorithms.student_encoder import StudentEncoder
from hlc.algorithms.teacher_encoder import TeacherEncoder

MODES = ("mixed", "teacher", "student")
"""Which encoder feeds which row: by the role group, or one encoder for every row."""

ENCODER_SETS = ("teacher_encoder", "student_points", "student_points_mask", "role")
"""obs_groups sets this model reads besides its own ``obs_set`` (the proprioception)."""


class TeacherStudentActor(MLPModel):
    """rsl-rl actor whose MLP input is ``[proprio, l]``, ``l`` from the row's own encoder.

    ``obs_groups[obs_set]`` names the proprioception groups (normalized by the inherited
    empirical normalizer); ``obs_groups["teacher_encoder"]`` the teacher encoder's inputs
    (concatenated); ``obs_groups["student_points"]`` and ``["student_points_mask"]`` one group
    each, the cloud (N, K, 3) and its mask (N, K); ``obs_groups["role"]`` one (N, 1) group,
    0 = teacher row, 1 = student row (read in ``mode="mixed"`` only). Both encoders are always
    built (same state dict in every mode), so a two-stage teacher checkpoint loads into a
    student-mode model.

    Args:
        obs: Observations, used for the dimensions only.
        obs_groups: Observation sets, see above.
        obs_set: Set holding the proprioception groups (e.g. "actor", "teacher", "student").
        output_dim: Action dimension.
        hidden_dims: Hidden layers of the shared policy MLP.
        activation: Activation of every MLP.
        obs_normalization: Empirical normalization of the proprioception.
        distribution_cfg: rsl-rl output distribution config (None: deterministic model).
        mode: "mixed" (role decides), "teacher" or "student" (one encoder for every row).
        latent_dim: Dimension of the latent ``l``.
        teacher_encoder_hidden_dims: Hidden layers of the teacher encoder.
        student_point_dims: Widths of the student PointNet's per-point MLP.
        student_head_dims: Hidden layers of the student encoder's head.
        student_uses_proprio: Whether the student head also reads the normalized proprioception.
    """

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        hidden_dims: tuple[int, ...] | list[int] = (128, 128, 128),
        activation: str = "elu",
        obs_normalization: bool = False,
        distribution_cfg: dict | None = None,
        mode: str = "mixed",
        latent_dim: int = 32,
        teacher_encoder_hidden_dims: tuple[int, ...] | list[int] = (128, 64),
        student_point_dims: tuple[int, ...] | list[int] = (32, 64),
        student_head_dims: tuple[int, ...] | list[int] = (64,),
        student_uses_proprio: bool = False,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        for name in ENCODER_SETS:
            if name not in obs_groups:
                raise ValueError(f"obs_groups lacks the '{name}' set the TeacherStudentActor reads")
        for name in ("student_points", "student_points_mask", "role"):
            if len(obs_groups[name]) != 1:
                raise ValueError(
                    f"obs_groups['{name}'] must name one group, got {obs_groups[name]}"
                )
        self._latent_dim = latent_dim  # read by _get_latent_dim() inside MLPModel.__init__
        super().__init__(
            obs,
            obs_groups,
            obs_set,
            output_dim,
            hidden_dims,
            activation,
            obs_normalization,
            distribution_cfg,
        )
        self.mode = mode
        self.teacher_groups = list(obs_groups["teacher_encoder"])
        self.points_group = obs_groups["student_points"][0]
        self.points_mask_group = obs_groups["student_points_mask"][0]
        self.role_group = obs_groups["role"][0]
        points = obs[self.points_group]
        mask = obs[self.points_mask_group]
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(
                f"group '{self.points_group}' must be (N, K, 3), got {tuple(points.shape)}"
            )
        if tuple(mask.shape) != tuple(points.shape[:2]):
            raise ValueError(
                f"group '{self.points_mask_group}' must be (N, K) = {tuple(points.shape[:2])}, "
                f"got {tuple(mask.shape)}"
            )
        teacher_dim = 0
        for group in self.teacher_groups:
            if obs[group].dim() != 2:
                raise ValueError(
                    f"teacher encoder group '{group}' must be 2-D, got {tuple(obs[group].shape)}"
                )
            teacher_dim += obs[group].shape[-1]
        self.teacher_input_dim = teacher_dim
        self.teacher_group_dims = [int(obs[g].shape[-1]) for g in self.teacher_groups]
        self.num_points = points.shape[1]
        self.student_uses_proprio = student_uses_proprio
        self.teacher_encoder = TeacherEncoder(
            teacher_dim, latent_dim, teacher_encoder_hidden_dims, activation
        )
        self.student_encoder = StudentEncoder(
            latent_dim,
            student_point_dims,
            student_head_dims,
            extra_dim=self.obs_dim if student_uses_proprio else 0,
            activation=activation,
        )

    def _get_latent_dim(self) -> int:
        """Return the policy MLP's input size: proprioception plus the encoder latent."""
        return self.obs_dim + self._latent_dim

    # Encoders -------------------------------------------------------------------------------
    def proprio(self, obs: TensorDict) -> torch.Tensor:
        """Return the normalized proprioception, shape (B, obs_dim)."""
        return self.obs_normalizer(torch.cat([obs[g] for g in self.obs_groups], dim=-1))

    def teacher_latent(self, obs: TensorDict, rows: torch.Tensor | None = None) -> torch.Tensor:
        """Return the teacher encoder's latent for ``rows`` (indices; None: every row)."""
        inputs = [obs[g] if rows is None else obs[g][rows] for g in self.teacher_groups]
        return self.teacher_encoder(torch.cat(inputs, dim=-1))

    def student_latent(
        self, obs: TensorDict, proprio: torch.Tensor | None = None, rows: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Return the student encoder's latent for ``rows`` (indices; None: every row).

        ``proprio`` (the normalized proprioception of the same rows) is computed if needed
        and not given.
        """
        points, mask = obs[self.points_group], obs[self.points_mask_group]
        if rows is not None:
            points, mask = points[rows], mask[rows]
        extra = None
        if self.student_uses_proprio:
            if proprio is None:
                proprio = self.proprio(obs)
                proprio = proprio if rows is None else proprio[rows]
            extra = proprio
        return self.student_encoder(points, mask, extra)

    def student_rows(self, obs: TensorDict) -> torch.Tensor:
        """Return a bool (B,) tensor: True where the row belongs to the student group."""
        return obs[self.role_group].reshape(-1) > 0.5

    def encoder_latent(self, obs: TensorDict, proprio: torch.Tensor) -> torch.Tensor:
        """Return ``l`` per row (B, latent_dim): each encoder runs only on its own rows."""
        if self.mode == "teacher":
            return self.teacher_latent(obs)
        if self.mode == "student":
            return self.student_latent(obs, proprio)
        is_student = self.student_rows(obs)
        s_idx = torch.nonzero(is_student).squeeze(-1)
        t_idx = torch.nonzero(~is_student).squeeze(-1)
        latent = proprio.new_zeros(proprio.shape[0], self._latent_dim)
        if t_idx.numel() > 0:
            latent = latent.index_copy(0, t_idx, self.teacher_latent(obs, t_idx))
        if s_idx.numel() > 0:
            latent = latent.index_copy(0, s_idx, self.student_latent(obs, proprio[s_idx], s_idx))
        return latent

    def get_latent(
        self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: HiddenState = None
    ) -> torch.Tensor:
        """Return the policy MLP input ``[normalized proprio, l]``."""
        proprio = self.proprio(obs)
        return torch.cat([proprio, self.encoder_latent(obs, proprio)], dim=-1)

    # Export ---------------------------------------------------------------------------------
    def as_jit(self, role: str = "student") -> nn.Module:
        """Return a TorchScript-compatible deterministic policy of the given role."""
        from hlc.algorithms.export import make_export_policy

        return make_export_policy(self, role)

    def as_onnx(self, verbose: bool = False, role: str = "student") -> nn.Module:
        """Return an ONNX-exportable deterministic policy of the given role."""
        from hlc.algorithms.export import make_export_policy

        return make_export_policy(self, role)
