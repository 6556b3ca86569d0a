"""Concurrent teacher-student PPO: rsl-rl's PPO on two env groups plus latent reconstruction."""

from __future__ import annotations

import torch
import torch.nn as nn
from rsl_rl.algorithms import PPO
from rsl_rl.env import VecEnv
from rsl_rl.models import MLPModel
from rsl_rl.storage import RolloutStorage
from rsl_rl.utils import reduce_gradients_in_buckets, resolve_class, resolve_obs_groups
from tensordict import TensorDict

from hlc.algorithms.teacher_student_actor import ENCODER_SETS, TeacherStudentActor

REC_ROWS = ("student", "all")
"""Rows the reconstruction loss averages over."""


class TeacherStudentPPO(PPO):
    """PPO on a teacher group and a student group acting at the same time.

    Each mini-batch's loss is the sum, over the two groups, of rsl-rl's PPO loss (clipped
    surrogate + value loss - entropy bonus), each term a mean over the group's own rows; a
    group absent from a mini-batch adds nothing. After the PPO epochs,
    ``L_rec = mean_rows ||l_student - stopgrad(l_teacher)||^2`` (squared norm summed over the
    latent, averaged over the rollout's rows) updates the student encoder only, with its own
    Adam optimizer. The group of a row is its ``role`` observation (0 teacher, 1 student).
    The KL-adaptive learning rate and the normalizer updates use every row.

    Args (besides rsl-rl's PPO ones):
        normalize_advantage_per_group: Normalize advantages within each group (else over all).
        use_rec_loss: False is the "no L_rec" ablation; "rec" is then still measured and logged.
        rec_learning_rate: Adam learning rate of the L_rec step.
        rec_num_epochs: Epochs of the L_rec step over the rollout.
        rec_num_mini_batches: Mini-batches per L_rec epoch.
        rec_rows: "student" (student-group rows only) or "all" rows of the rollout.
    """

    actor: TeacherStudentActor

    def __init__(
        self,
        actor: TeacherStudentActor,
        critic: MLPModel,
        storage: RolloutStorage,
        *,
        learning_rate: float = 5e-4,
        normalize_advantage_per_group: bool = True,
        use_rec_loss: bool = True,
        rec_learning_rate: float = 5e-4,
        rec_num_epochs: int = 2,
        rec_num_mini_batches: int = 4,
        rec_rows: str = "student",
        **ppo_kwargs: object,
    ) -> None:
        if not isinstance(actor, TeacherStudentActor) or actor.mode != "mixed":
            raise ValueError("TeacherStudentPPO needs a TeacherStudentActor in mode 'mixed'")
        if ppo_kwargs.get("rnd_cfg") or ppo_kwargs.get("symmetry_cfg"):
            raise ValueError(
                "TeacherStudentPPO supports neither the RND nor the symmetry extension"
            )
        if ppo_kwargs.get("normalize_advantage_per_mini_batch"):
            raise ValueError(
                "normalize_advantage_per_mini_batch is not supported: use per-group normalization"
            )
        if rec_rows not in REC_ROWS:
            raise ValueError(f"rec_rows must be one of {REC_ROWS}, got {rec_rows!r}")
        if rec_num_epochs < 1 or rec_num_mini_batches < 1 or rec_learning_rate <= 0.0:
            raise ValueError(
                "rec_num_epochs, rec_num_mini_batches and rec_learning_rate must be positive"
            )
        super().__init__(actor, critic, storage, learning_rate=learning_rate, **ppo_kwargs)  # type: ignore[arg-type]
        self.normalize_advantage_per_group = normalize_advantage_per_group
        self.use_rec_loss = use_rec_loss
        self.rec_learning_rate = rec_learning_rate
        self.rec_num_epochs = rec_num_epochs
        self.rec_num_mini_batches = rec_num_mini_batches
        self.rec_rows = rec_rows
        self.rec_optimizer = torch.optim.Adam(
            actor.student_encoder.parameters(), lr=rec_learning_rate
        )

    # Returns --------------------------------------------------------------------------------
    def compute_returns(self, obs: TensorDict) -> None:
        """Compute GAE returns, then (optionally) normalize advantages within each group."""
        super().compute_returns(obs)
        if not self.normalize_advantage_per_group:
            return
        st = self.storage
        adv = st.returns - st.values
        is_student = (st.observations[self._raw_actor.role_group] > 0.5).reshape(adv.shape)
        for rows in (is_student, ~is_student):
            if rows.sum() > 1:
                a = adv[rows]
                adv[rows] = (a - a.mean()) / (a.std() + 1e-8)
            elif rows.sum() == 1:
                adv[rows] = 0.0
        st.advantages = adv

    # PPO update -----------------------------------------------------------------------------
    def _group_loss(
        self,
        rows: torch.Tensor,
        batch: RolloutStorage.Batch,
        log_prob: torch.Tensor,
        values: torch.Tensor,
        entropy: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Return (loss, surrogate, value loss, entropy) of one group's rows (bool mask)."""
        adv = batch.advantages.reshape(-1)[rows]  # type: ignore[union-attr]
        ratio = torch.exp(log_prob[rows] - batch.old_actions_log_prob.reshape(-1)[rows])  # type: ignore[union-attr]
        surrogate = torch.max(
            -adv * ratio, -adv * torch.clamp(ratio, 1.0 - self.clip_param, 1.0 + self.clip_param)
        ).mean()
        v, v_old, ret = values[rows], batch.values[rows], batch.returns[rows]  # type: ignore[index]
        if self.use_clipped_value_loss:
            v_clipped = v_old + (v - v_old).clamp(-self.clip_param, self.clip_param)
            value_loss = torch.max((v - ret).pow(2), (v_clipped - ret).pow(2)).mean()
        else:
            value_loss = (ret - v).pow(2).mean()
        ent = entropy[rows].mean()
        loss = surrogate + self.value_loss_coef * value_loss - self.entropy_coef * ent
        return loss, surrogate, value_loss, ent

    def _adapt_learning_rate(
        self, batch: RolloutStorage.Batch, params: tuple[torch.Tensor, ...]
    ) -> None:
        """rsl-rl's KL-adaptive learning rate (single process or multi-GPU)."""
        with torch.inference_mode():
            kl = self.actor.get_kl_divergence(batch.old_distribution_params, params)  # type: ignore[arg-type]
            kl_mean = torch.mean(kl)
            if self.is_multi_gpu:
                torch.distributed.all_reduce(kl_mean, op=torch.distributed.ReduceOp.SUM)
                kl_mean /= self.gpu_world_size
            if self.gpu_global_rank == 0:
                if kl_mean > self.desired_kl * 2.0:
                    self.learning_rate = max(1e-5, self.learning_rate / 1.5)
                elif self.desired_kl / 2.0 > kl_mean > 0.0:
                    self.learning_rate = min(1e-2, self.learning_rate * 1.5)
            if self.is_multi_gpu:
                lr_tensor = torch.tensor(self.learning_rate, device=self.device)
                torch.distributed.broadcast(lr_tensor, src=0)
                self.learning_rate = lr_tensor.item()
            for group in self.optimizer.param_groups:
                group["lr"] = self.learning_rate

    def update(self) -> dict[str, float]:
        """PPO epochs on the summed per-group losses, then the L_rec step; return mean losses.

        Loss dict: "value", "surrogate", "entropy" (sums over the groups, as optimized),
        "surrogate_teacher", "surrogate_student", and "rec" (mean L_rec of the step).
        """
        sums = dict.fromkeys(
            ("value", "surrogate", "entropy", "surrogate_teacher", "surrogate_student"), 0.0
        )
        role_group = self._raw_actor.role_group
        generator = self.storage.mini_batch_generator(
            self.num_mini_batches, self.num_learning_epochs
        )
        for batch in generator:
            with torch.amp.autocast(  # type: ignore[attr-defined]
                device_type=torch.device(self.device).type,
                enabled=self.use_mixed_precision,
                dtype=torch.bfloat16,
            ):
                self.actor(batch.observations, stochastic_output=True)
                log_prob = self.actor.get_output_log_prob(batch.actions)  # type: ignore[arg-type]
                values = self.critic(batch.observations)
                params = self.actor.output_distribution_params
                entropy = self.actor.output_entropy
                if self.desired_kl is not None and self.schedule == "adaptive":
                    self._adapt_learning_rate(batch, params)
                is_student = batch.observations[role_group].reshape(-1) > 0.5  # type: ignore[index]
                loss = torch.zeros((), device=self.device)
                for name, rows in (("teacher", ~is_student), ("student", is_student)):
                    if not bool(rows.any()):
                        continue
                    g_loss, g_surr, g_value, g_ent = self._group_loss(
                        rows, batch, log_prob, values, entropy
                    )
                    loss = loss + g_loss
                    sums["surrogate"] += g_surr.item()
                    sums[f"surrogate_{name}"] += g_surr.item()
                    sums["value"] += g_value.item()
                    sums["entropy"] += g_ent.item()
            self.optimizer.zero_grad()
            loss.backward()
            if self.is_multi_gpu:
                self.reduce_parameters()
            nn.utils.clip_grad_norm_(self.actor.parameters(), self.max_grad_norm)
            nn.utils.clip_grad_norm_(self.critic.parameters(), self.max_grad_norm)
            self.optimizer.step()

        obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(obs)  # type: ignore[arg-type]
        self.critic.update_normalization(obs)  # type: ignore[arg-type]
        num_updates = self.num_learning_epochs * self.num_mini_batches
        loss_dict = {k: v / num_updates for k, v in sums.items()}
        loss_dict["rec"] = self.update_reconstruction(obs)
        self.storage.clear()
        return loss_dict

    # Latent reconstruction ------------------------------------------------------------------
    def reconstruction_loss(self, obs: TensorDict) -> torch.Tensor:
        """Return ``mean ||l_student - stopgrad(l_teacher)||^2`` over the rows of ``obs``."""
        actor = self._raw_actor
        with torch.no_grad():
            target = actor.teacher_latent(obs)
            proprio = actor.proprio(obs) if actor.student_uses_proprio else None
        return (actor.student_latent(obs, proprio) - target).pow(2).sum(dim=-1).mean()

    def update_reconstruction(self, obs: TensorDict) -> float:
        """Run the L_rec step over the flattened rollout ``obs``; return its mean loss.

        With ``use_rec_loss=False`` nothing is updated and the loss is only measured.
        Only the student encoder's parameters change (its own optimizer).
        """
        actor = self._raw_actor
        if self.rec_rows == "student":
            obs = obs[torch.nonzero(actor.student_rows(obs)).squeeze(-1)]
        n = obs.batch_size[0]
        if n == 0:
            return 0.0
        if not self.use_rec_loss:
            with torch.no_grad():
                return self.reconstruction_loss(obs).item()
        mini = max(1, n // self.rec_num_mini_batches)
        total, count = 0.0, 0
        for _ in range(self.rec_num_epochs):
            perm = torch.randperm(n, device=obs.device)
            for start in range(0, mini * self.rec_num_mini_batches, mini):
                idx = perm[start : start + mini]
                if idx.numel() == 0:
                    continue
                loss = self.reconstruction_loss(obs[idx])
                self.rec_optimizer.zero_grad()
                loss.backward()
                if self.is_multi_gpu:
                    reduce_gradients_in_buckets(
                        actor.student_encoder.parameters(),
                        self.gpu_world_size,
                        self.grad_reduce_bucket_mb,
                    )
                self.rec_optimizer.step()
                total += loss.item()
                count += 1
        return total / max(count, 1)

    # Save / load ----------------------------------------------------------------------------
    def save(self) -> dict:
        """Return rsl-rl's saved dict plus the student encoder's optimizer state.

        Both encoders are part of the actor's state dict.
        """
        saved = super().save()
        saved["rec_optimizer_state_dict"] = self.rec_optimizer.state_dict()
        return saved

    def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
        """Load like rsl-rl's PPO; ``load_cfg["rec_optimizer"]`` (default with optimizer) too.

        A two-stage (rsl-rl Distillation) checkpoint loads its student model as the actor, or
        its teacher with ``load_cfg={"two_stage_role": "teacher"}``; critic, optimizers and
        iteration are then left as they are (for evaluation: set every env's role to match).
        """
        if "actor_state_dict" not in loaded_dict and "student_state_dict" in loaded_dict:
            role = (load_cfg or {}).get("two_stage_role", "student")
            if role not in ("student", "teacher"):
                raise ValueError(f"two_stage_role must be 'student' or 'teacher', got {role!r}")
            self._raw_actor.load_state_dict(loaded_dict[f"{role}_state_dict"], strict=strict)
            return False
        load_iteration = super().load(loaded_dict, load_cfg, strict)
        want = (
            True
            if load_cfg is None
            else load_cfg.get("rec_optimizer", load_cfg.get("optimizer", False))
        )
        if want and "rec_optimizer_state_dict" in loaded_dict:
            self.rec_optimizer.load_state_dict(loaded_dict["rec_optimizer_state_dict"])
        return load_iteration

    # Construction ---------------------------------------------------------------------------
    @staticmethod
    def construct_algorithm(
        obs: TensorDict, env: VecEnv, cfg: dict, device: str
    ) -> TeacherStudentPPO:
        """Build actor, critic, storage and algorithm from rsl-rl's train_cfg.

        ``cfg["obs_groups"]`` must hold "actor", "critic" and the sets of
        :data:`~hlc.algorithms.teacher_student_actor.ENCODER_SETS` (see
        :func:`hlc.algorithms.config.obs_groups`); 3-D groups (the point cloud) are fine for
        the storage and the student encoder, and must not be routed to an MLP set.
        """
        alg_class, alg_cfg = resolve_class(cfg["algorithm"])
        actor_class, actor_cfg = resolve_class(cfg["actor"])
        critic_class, critic_cfg = resolve_class(cfg["critic"])
        missing = [s for s in ("actor", "critic", *ENCODER_SETS) if s not in cfg["obs_groups"]]
        if missing:
            raise ValueError(
                f"obs_groups lacks the sets {missing} (see hlc.algorithms.config.obs_groups)"
            )
        cfg["obs_groups"] = resolve_obs_groups(obs, cfg["obs_groups"], ["actor", "critic"])
        for set_name in ("actor", "critic"):
            for group in cfg["obs_groups"][set_name]:
                if obs[group].dim() != 2:
                    raise ValueError(
                        f"obs set '{set_name}' feeds an MLP and takes 2-D groups only; "
                        f"'{group}' has shape {tuple(obs[group].shape)}"
                    )
        actor = actor_class(obs, cfg["obs_groups"], "actor", env.num_actions, **actor_cfg).to(
            device
        )
        critic = critic_class(obs, cfg["obs_groups"], "critic", 1, **critic_cfg).to(device)
        storage = RolloutStorage(
            "rl", env.num_envs, cfg["num_steps_per_env"], obs, [env.num_actions], device
        )
        alg = alg_class(
            actor, critic, storage, device=device, **alg_cfg, multi_gpu_cfg=cfg.get("multi_gpu")
        )
        alg.compile(cfg.get("torch_compile_mode"))
        return alg
