"""Deployment exports (TorchScript, ONNX) of the teacher and student policies, encoders included."""

from __future__ import annotations

import copy
import os

import torch
import torch.nn as nn

from hlc.algorithms.teacher_student_actor import TeacherStudentActor

ROLES = ("teacher", "student")
"""Policies that can be exported."""


class _PolicyHead(nn.Module):
    """Normalizer, shared policy MLP and deterministic output copied from an actor.

    ``get_dummy_inputs``, ``input_names`` and ``output_names`` serve rsl-rl's
    ``OnPolicyRunner.export_policy_to_onnx``.
    """

    __jit_unused_properties__ = ["input_names", "output_names"]
    role = ""

    def __init__(self, actor: TeacherStudentActor) -> None:
        super().__init__()
        self.obs_normalizer = copy.deepcopy(actor.obs_normalizer)
        self.mlp = copy.deepcopy(actor.mlp)
        if actor.distribution is not None:
            self.deterministic_output = actor.distribution.as_deterministic_output_module()
        else:
            self.deterministic_output = nn.Identity()
        self.proprio_dim = actor.obs_dim

    def act(self, proprio: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        """Return the deterministic action from normalized proprio and a latent."""
        return self.deterministic_output(self.mlp(torch.cat([proprio, latent], dim=-1)))

    @torch.jit.unused
    def get_dummy_inputs(self) -> tuple[torch.Tensor, ...]:
        """Return zero inputs (batch 1) of the right shapes."""
        return dummy_inputs(self, batch=1)  # type: ignore[arg-type]

    @property
    def input_names(self) -> list[str]:
        """Return the ONNX input names."""
        return input_names(self.role)

    @property
    def output_names(self) -> list[str]:
        """Return the ONNX output names."""
        return ["actions"]


class TeacherPolicy(_PolicyHead):
    """Deterministic teacher policy: (proprio, privileged, shape_latent) -> action."""

    role = "teacher"

    def __init__(self, actor: TeacherStudentActor) -> None:
        super().__init__(actor)
        if len(actor.teacher_groups) != 2:
            raise ValueError(
                "the teacher export takes two teacher inputs (privileged, shape_latent); "
                f"the actor's teacher encoder reads {actor.teacher_groups}"
            )
        self.teacher_encoder = copy.deepcopy(actor.teacher_encoder)
        self.teacher_group_dims = list(actor.teacher_group_dims)

    def forward(
        self, proprio: torch.Tensor, privileged: torch.Tensor, shape_latent: torch.Tensor
    ) -> torch.Tensor:
        """Return the action, shape (B, A)."""
        p = self.obs_normalizer(proprio)
        latent = self.teacher_encoder(torch.cat([privileged, shape_latent], dim=-1))
        return self.act(p, latent)

    @torch.jit.export
    def reset(self) -> None:
        """No recurrent state (kept for rsl-rl's exporter interface)."""
        pass


class StudentPolicy(_PolicyHead):
    """Deterministic student policy: (proprio, points, points_mask) -> action."""

    role = "student"

    def __init__(self, actor: TeacherStudentActor) -> None:
        super().__init__(actor)
        self.student_encoder = copy.deepcopy(actor.student_encoder)
        self.uses_proprio = actor.student_uses_proprio
        self.num_points = actor.num_points

    def forward(
        self, proprio: torch.Tensor, points: torch.Tensor, points_mask: torch.Tensor
    ) -> torch.Tensor:
        """Return the action, shape (B, A); ``points`` (B, K, 3), ``points_mask`` (B, K)."""
        p = self.obs_normalizer(proprio)
        if self.uses_proprio:
            latent = self.student_encoder(points, points_mask, p)
        else:
            latent = self.student_encoder(points, points_mask, None)
        return self.act(p, latent)

    @torch.jit.export
    def reset(self) -> None:
        """No recurrent state (kept for rsl-rl's exporter interface)."""
        pass


def make_export_policy(actor: TeacherStudentActor, role: str) -> TeacherPolicy | StudentPolicy:
    """Return an eval-mode CPU copy of ``actor``'s deterministic policy for ``role``."""
    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}, got {role!r}")
    if len(actor.obs_groups) != 1:
        raise ValueError(
            f"export needs one proprioception group, the actor reads {actor.obs_groups}"
        )
    policy = TeacherPolicy(actor) if role == "teacher" else StudentPolicy(actor)
    return policy.to("cpu").eval()


def dummy_inputs(policy: TeacherPolicy | StudentPolicy, batch: int = 1) -> tuple[torch.Tensor, ...]:
    """Return zero inputs of the right shapes for ``policy``."""
    proprio = torch.zeros(batch, policy.proprio_dim)
    if isinstance(policy, TeacherPolicy):
        d_priv, d_shape = policy.teacher_group_dims
        return proprio, torch.zeros(batch, d_priv), torch.zeros(batch, d_shape)
    k = policy.num_points
    return proprio, torch.zeros(batch, k, 3), torch.ones(batch, k)


def input_names(role: str) -> list[str]:
    """Return the exported policy's input names for ``role``."""
    if role == "teacher":
        return ["proprio", "privileged", "shape_latent"]
    return ["proprio", "points", "points_mask"]


def export_jit(actor: TeacherStudentActor, path: str, role: str = "student") -> str:
    """Script and save the ``role`` policy to ``path`` (TorchScript); return the path."""
    policy = make_export_policy(actor, role)
    scripted = torch.jit.script(policy)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    scripted.save(path)
    return path


def export_onnx(
    actor: TeacherStudentActor,
    path: str,
    role: str = "student",
    example_inputs: tuple[torch.Tensor, ...] | None = None,
) -> str:
    """Export the ``role`` policy to ONNX (opset 18, dynamic batch); return the path.

    Args:
        actor: The trained actor.
        path: Output file.
        role: "teacher" or "student".
        example_inputs: Inputs to trace with (default: zeros of the right shapes, batch 2).
    """
    policy = make_export_policy(actor, role)
    inputs = example_inputs if example_inputs is not None else dummy_inputs(policy, batch=2)
    names = input_names(role)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    torch.onnx.export(
        policy,
        inputs,
        path,
        export_params=True,
        opset_version=18,
        input_names=names,
        output_names=["actions"],
        dynamic_axes={**{n: {0: "batch"} for n in names}, "actions": {0: "batch"}},
        dynamo=False,
    )
    return path
