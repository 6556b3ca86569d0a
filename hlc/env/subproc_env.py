"""SubprocLocoManipEnv: the same environment split over worker processes (one per core).

Each worker runs a :class:`~hlc.env.loco_manip_env.LocoManipEnv` over a contiguous slice
of the envs (its own seed, derived from the config's seed and the worker index, so a
fixed number of workers gives the same numbers run after run). The parent stacks the
workers' observation groups. The teacher/student layout is the single process's: envs
``[0, num_teacher_envs)`` are teachers.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
from collections.abc import Callable

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from hlc.env.config import EnvConfig
from hlc.env.loco_manip_env import check_actions, episode_extras, observation_dict


def _split(n: int, k: int) -> list[int]:
    base, extra = divmod(n, k)
    return [base + (i < extra) for i in range(k)]


def _worker(conn, cfg: EnvConfig, kwargs: dict) -> None:
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    torch.set_num_threads(1)
    from hlc.env.loco_manip_env import LocoManipEnv

    try:
        env = LocoManipEnv(cfg, **kwargs)
        conn.send(("ok", env.observation_arrays, (env.num_teacher_envs, env.num_actions)))
        while True:
            cmd, payload = conn.recv()
            if cmd == "step":
                rewards, dones = env.step_arrays(payload)
                conn.send((env.observation_arrays, rewards, dones, env.last_episodes))
            elif cmd == "close":
                break
    except Exception as exc:  # report to the parent instead of hanging it
        conn.send(("error", f"{type(exc).__name__}: {exc}", (0, 0)))
    finally:
        conn.close()


class SubprocLocoManipEnv(VecEnv):
    """:class:`LocoManipEnv` over ``cfg.workers`` processes (same observations, same API).

    Args:
        cfg: the environment's configuration (``cfg.workers`` >= 2).
        device: torch device of the returned tensors.
        sampler: as for LocoManipEnv; must be picklable (a module-level class or function).
        **kwargs: further LocoManipEnv arguments (``terminate_on_success``, ``perception``).
    """

    def __init__(
        self,
        cfg: EnvConfig,
        device: str = "cpu",
        sampler: Callable | None = None,
        **kwargs,
    ) -> None:
        if cfg.workers < 2:
            raise ValueError(f"workers must be >= 2 for SubprocLocoManipEnv; got {cfg.workers}")
        if cfg.num_envs < cfg.workers:
            raise ValueError(f"num_envs ({cfg.num_envs}) must be >= workers ({cfg.workers})")
        self.cfg = cfg
        self.device = torch.device(device)
        self.num_envs = cfg.num_envs
        self.max_episode_length = cfg.episode_steps
        self.teacher_fraction = cfg.teacher_fraction
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
        self.sizes = _split(cfg.num_envs, cfg.workers)
        self.offsets = np.concatenate([[0], np.cumsum(self.sizes)[:-1]]).astype(int)
        ctx = mp.get_context("spawn")
        self._conns, self._procs = [], []
        teachers = cfg.num_teacher_envs
        for k, n in enumerate(self.sizes):
            # The same layout as one process: envs [0, num_teacher_envs) are teachers.
            t_k = int(np.clip(teachers - self.offsets[k], 0, n))
            sub = dataclasses.replace(
                cfg, num_envs=n, workers=1, seed=cfg.seed + 1000 * k, teacher_fraction=t_k / n
            )
            # A sampler that hands out a fixed episode list (evaluation) is sharded.
            shard = sampler.shard(k, cfg.workers) if hasattr(sampler, "shard") else sampler
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(child, sub, {**kwargs, "sampler": shard}))
            p.daemon = True
            p.start()
            child.close()
            self._conns.append(parent)
            self._procs.append(p)
        obs, teachers = [], 0
        for conn in self._conns:
            status, payload, (nt, na) = conn.recv()
            if status == "error":
                self.close()
                raise ValueError(f"an environment worker failed: {payload}")
            obs.append(payload)
            teachers += nt
            self.num_actions = na
        self.num_teacher_envs = teachers
        self._obs = {k: np.concatenate([o[k] for o in obs]) for k in obs[0]}
        self.last_episodes: list[dict] = []

    def get_observations(self) -> TensorDict:
        """Return the current observations as a TensorDict of named groups."""
        return observation_dict(self._obs, self.num_envs, self.device)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Step every worker with its slice of the actions (N, 9)."""
        a = check_actions(actions.detach().cpu().numpy(), self.num_envs, self.num_actions)
        for conn, off, n in zip(self._conns, self.offsets, self.sizes, strict=True):
            conn.send(("step", a[off : off + n]))
        parts = [conn.recv() for conn in self._conns]
        self._obs = {k: np.concatenate([p[0][k] for p in parts]) for k in parts[0][0]}
        rewards = np.concatenate([p[1] for p in parts])
        dones = np.concatenate([p[2] for p in parts])
        self.last_episodes = []
        for off, p in zip(self.offsets, parts, strict=True):
            for e in p[3]:
                self.last_episodes.append({**e, "env": int(e["env"] + off)})
        self.episode_length_buf += 1
        self.episode_length_buf[torch.from_numpy(dones)] = 0
        return (
            self.get_observations(),
            torch.as_tensor(rewards, dtype=torch.float32, device=self.device),
            torch.as_tensor(dones, dtype=torch.bool, device=self.device),
            episode_extras(self.last_episodes, self.num_envs, self.device),
        )

    def close(self) -> None:
        """Stop the workers."""
        for conn in self._conns:
            try:
                conn.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for p in self._procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
