"""SubprocLocoManipEnv: the same environment split over worker processes (one per core).

Each worker runs a :class:`~hlc.env.loco_manip_env.LocoManipEnv` over its share of the
envs (its own seed, derived from the config's seed and the worker index, so a fixed
number of workers gives the same numbers run after run). The parent gathers the
workers' observation groups. The teacher/student layout is the single process's: envs
``[0, num_teacher_envs)`` are teachers. Each worker gets an even share of the teachers
*and* of the students (a student env, which renders its cameras, costs about twice a
teacher's): worker ``k`` holds a contiguous block of the teachers followed by a
contiguous block of the students (:func:`worker_envs`).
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


def worker_envs(num_envs: int, num_teachers: int, workers: int) -> list[np.ndarray]:
    """Return the global env indices of each worker, in the worker's order.

    Worker ``k`` gets the ``k``-th block of ``_split`` of the teachers, then the ``k``-th
    block of the students (its own teachers first, as a :class:`LocoManipEnv` has them).
    When that would leave a worker without envs, the envs are split in contiguous blocks.
    """
    t, s = _split(num_teachers, workers), _split(num_envs - num_teachers, workers)
    if min(a + b for a, b in zip(t, s, strict=True)) == 0:
        off = np.cumsum([0] + _split(num_envs, workers))
        return [np.arange(off[k], off[k + 1]) for k in range(workers)]
    t_off, s_off = np.cumsum([0] + t), num_teachers + np.cumsum([0] + s)
    return [
        np.r_[t_off[k] : t_off[k + 1], s_off[k] : s_off[k + 1]].astype(int) for k in range(workers)
    ]


def _worker(conn, cfg: EnvConfig, kwargs: dict) -> None:
    import os
    import time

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
            elif cmd == "cpu_time":
                conn.send(time.process_time())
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
        teachers = cfg.num_teacher_envs
        self.env_ids = worker_envs(cfg.num_envs, teachers, cfg.workers)
        """Global env indices of each worker's envs, in the worker's order."""
        self.sizes = [len(ids) for ids in self.env_ids]
        ctx = mp.get_context("spawn")
        self._conns, self._procs = [], []
        for k, ids in enumerate(self.env_ids):
            # The same layout as one process: envs [0, num_teacher_envs) are teachers.
            n, t_k = len(ids), int((ids < teachers).sum())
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
        self._obs = self._gather(obs)
        self.last_episodes: list[dict] = []

    def _gather(self, parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        """Put the workers' observation groups at their envs' global rows."""
        out = {}
        for key, first in parts[0].items():
            buf = np.empty((self.num_envs, *first.shape[1:]), first.dtype)
            for ids, part in zip(self.env_ids, parts, strict=True):
                buf[ids] = part[key]
            out[key] = buf
        return out

    def get_observations(self) -> TensorDict:
        """Return the current observations as a TensorDict of named groups."""
        return observation_dict(self._obs, self.num_envs, self.device)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Step every worker with its slice of the actions (N, 9)."""
        a = check_actions(actions.detach().cpu().numpy(), self.num_envs, self.num_actions)
        for conn, ids in zip(self._conns, self.env_ids, strict=True):
            conn.send(("step", a[ids]))
        parts = [conn.recv() for conn in self._conns]
        self._obs = self._gather([p[0] for p in parts])
        rewards = np.empty(self.num_envs)
        dones = np.empty(self.num_envs, bool)
        self.last_episodes = []
        for ids, p in zip(self.env_ids, parts, strict=True):
            rewards[ids], dones[ids] = p[1], p[2]
            for e in p[3]:
                self.last_episodes.append({**e, "env": int(ids[e["env"]])})
        self.episode_length_buf += 1
        self.episode_length_buf[torch.from_numpy(dones)] = 0
        return (
            self.get_observations(),
            torch.as_tensor(rewards, dtype=torch.float32, device=self.device),
            torch.as_tensor(dones, dtype=torch.bool, device=self.device),
            episode_extras(self.last_episodes, self.num_envs, self.device),
        )

    def worker_cpu_time(self) -> float:
        """Return the CPU time in [s] the workers have used so far, summed over them."""
        for conn in self._conns:
            conn.send(("cpu_time", None))
        return float(sum(conn.recv() for conn in self._conns))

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
