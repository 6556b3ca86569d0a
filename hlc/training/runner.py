"""HlcRunner: rsl-rl's OnPolicyRunner with a progress bar, atomic checkpoints and resume."""

from __future__ import annotations

import contextlib
import io
import json
import os
import statistics
import time
from pathlib import Path

import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils.logger import Logger

from hlc.io import atomic_write_json


def _episode_mean(ep_extras: list[dict], key: str) -> float | None:
    values = [torch.as_tensor(e[key], dtype=torch.float).reshape(-1) for e in ep_extras if key in e]
    if not values:
        return None
    cat = torch.cat(values)
    return float(cat.mean()) if cat.numel() else None


def check_layout(saved: dict, current: dict, path: str) -> None:
    """Raise ``ValueError`` naming every difference between two observation layouts."""
    problems = []
    for group in sorted(set(saved["groups"]) | set(current["groups"])):
        a, b = saved["groups"].get(group), current["groups"].get(group)
        if a != b:
            problems.append(f"group {group!r}: checkpoint {a}, env {b}")
    if saved["num_actions"] != current["num_actions"]:
        problems.append(f"actions: checkpoint {saved['num_actions']}, env {current['num_actions']}")
    if problems:
        raise ValueError(
            f"checkpoint {path} does not fit this environment's observations: "
            + "; ".join(problems)
        )


class ProgressLogger(Logger):
    """rsl-rl's logger (TensorBoard scalars unchanged) with a one-line progress bar.

    The bar shows the iteration, ETA, steps/s, mean reward and the success rate of the
    episodes that ended in the iteration (``Episode/success`` from the env's extras).
    """

    def __init__(self, *args, progress: bool = True, total: int = 0, initial: int = 0, **kwargs):
        super().__init__(*args, **kwargs)
        self.history: list[dict] = []
        self._bar = None
        if progress:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=initial, unit="it", dynamic_ncols=True)
        self._success: list[float] = []

    def log(self, *args, **kwargs) -> None:  # noqa: D102 (rsl-rl's signature)
        success = _episode_mean(self.ep_extras, "Episode/success")
        lifted = _episode_mean(self.ep_extras, "Episode/lifted")
        if success is not None:
            self._success.append(success)
        # rsl-rl prints a block per iteration; keep its TensorBoard writes, drop the print.
        with contextlib.redirect_stdout(io.StringIO()):
            super().log(*args, **kwargs)
        it = kwargs.get("it", args[0] if args else 0)
        reward = statistics.mean(self.rewbuffer) if len(self.rewbuffer) else float("nan")
        recent = self._success[-10:]
        row = {
            "iteration": int(it),
            "mean_reward": reward,
            "success_rate": success,
            "success_rate_10it": sum(recent) / len(recent) if recent else None,
            "lifted_rate": lifted,
            "steps": int(self.tot_timesteps),
            "time_s": float(self.tot_time),
        }
        self.history.append(row)
        if self._bar is not None:
            sr = row["success_rate_10it"]
            self._bar.set_postfix(
                reward=f"{reward:.2f}",
                success=f"{100 * sr:.1f}%" if sr is not None else "-",
                steps=row["steps"],
            )
            self._bar.update(1)

    def close(self) -> None:
        """Close the progress bar."""
        if self._bar is not None:
            self._bar.close()


class HlcRunner(OnPolicyRunner):
    """OnPolicyRunner whose checkpoints are written atomically and which resumes exactly.

    Args:
        env: the environment.
        train_cfg: rsl-rl's train_cfg dict.
        log_dir: run folder (TensorBoard events and ``model_<it>.pt`` checkpoints).
        device: torch device.
        progress: show the progress bar.
    """

    def __init__(
        self,
        env: VecEnv,
        train_cfg: dict,
        log_dir: str | None,
        device: str = "cpu",
        progress: bool = True,
    ) -> None:
        with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints the models
            super().__init__(env, train_cfg, log_dir, device)
        self._progress = progress

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        """Run ``num_learning_iterations`` iterations from the current one."""
        old = self.logger
        self.logger = ProgressLogger(
            log_dir=old.log_dir,
            cfg=self.cfg,
            env_cfg=self.env.cfg,
            num_envs=self.env.num_envs,
            is_distributed=self.is_distributed,
            gpu_world_size=self.gpu_world_size,
            gpu_global_rank=self.gpu_global_rank,
            device=self.device,
            progress=self._progress,
            total=self.current_learning_iteration + num_learning_iterations,
            initial=self.current_learning_iteration,
        )
        self._past_history = []
        if old.log_dir is not None and (Path(old.log_dir) / "history.json").is_file():
            past = json.loads((Path(old.log_dir) / "history.json").read_text())
            it = self.current_learning_iteration
            self._past_history = [r for r in past if r["iteration"] < it]
        if self._past_history:  # a resumed run: steps and training time continue
            last = self._past_history[-1]
            self.logger.tot_timesteps = int(last.get("steps", 0))
            self.logger.tot_time = float(last.get("time_s", 0.0))
        t0 = time.time()
        threads = torch.get_num_threads()
        workers = int(getattr(getattr(self.env, "cfg", None), "workers", 1) or 1)
        update = self.alg.update
        patched = "update" in vars(self.alg)  # an instance attribute to put back
        switch = workers > 1 and threads > 1
        if switch:
            # While the env workers step, they have the cores: the parent's policy
            # inference runs on one thread (more only spin against the workers); the
            # PPO update, while the workers wait, gets all of them.
            def update_all_threads(*args, **kwargs):
                torch.set_num_threads(threads)
                try:
                    return update(*args, **kwargs)
                finally:
                    torch.set_num_threads(1)

            self.alg.update = update_all_threads
            torch.set_num_threads(1)
        try:
            super().learn(num_learning_iterations, init_at_random_ep_len)
        finally:
            self.logger.close()
            torch.set_num_threads(threads)
            if switch and patched:
                self.alg.update = update
            elif switch:
                del self.alg.update  # the class's method again
        self.wall_time = time.time() - t0
        # rsl-rl leaves the counter on the last iteration run; the next one follows it.
        self.current_learning_iteration += 1

    def observation_layout(self) -> dict:
        """Return the env's observation groups' shapes (per env) and the action size."""
        obs = self.env.get_observations()
        groups = {k: list(obs[k].shape[1:]) for k in obs.keys()}
        return {"groups": groups, "num_actions": int(self.env.num_actions)}

    def save(self, path: str, infos: dict | None = None) -> None:
        """Write the checkpoint to a temporary file, then rename it over ``path``."""
        saved = self.alg.save()
        saved["iter"] = self.current_learning_iteration
        saved["infos"] = {**(infos or {}), "observation_layout": self.observation_layout()}
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(f".{target.name}.tmp{os.getpid()}")
        torch.save(saved, tmp)
        os.replace(tmp, target)
        latest = target.with_name("latest.pt")
        tmp2 = latest.with_name(f".latest.pt.tmp{os.getpid()}")
        torch.save(saved, tmp2)
        os.replace(tmp2, latest)
        # The per-iteration history goes with every checkpoint (a killed run keeps it).
        history = getattr(self.logger, "history", None)
        if history is not None:
            past = getattr(self, "_past_history", [])
            atomic_write_json(target.with_name("history.json"), past + history)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True, map_location=None):
        """Load a checkpoint; training resumes at the iteration after the saved one.

        Raises:
            ValueError: the checkpoint was trained on another observation layout or
                action size (the message names the mismatching groups).
        """
        saved = torch.load(path, weights_only=False, map_location=map_location)
        layout = (saved.get("infos") or {}).get("observation_layout")
        if layout is not None:
            check_layout(layout, self.observation_layout(), path)
        infos = super().load(path, load_cfg, strict, map_location)
        self.current_learning_iteration += 1
        return infos
