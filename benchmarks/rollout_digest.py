"""Digests of seeded rollouts: whether a change keeps the environment's numbers bit for bit.

For speed-ups that must not change what training sees. Runs the env in-process (one
torch thread) for three cases: the default mix with a freshly initialized policy, the
default mix and the teacher group with the shipped policy. It hashes every step's
observation groups, rewards and dones (SHA-256, first 16 hex digits) and times the env
steps (CPU ms per env-step). With ``--base REV`` the same cases also run on a temporary
git worktree of ``REV`` (this script, importing that tree's code), and the table says
whether each digest is the same.

Usage: ``python benchmarks/rollout_digest.py [--base REV] [--steps 40] [--num-envs 16]``;
writes ``rollout_digest.json`` and ``.md`` under ``--out`` (default ``benchmarks/results``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from worktrees import REPO, checkouts, git, resolve  # noqa: E402

CASES = (("fresh policy, default mix", False, 0.75), ("shipped policy, default mix", True, 0.75))
CASES += (("shipped policy, teacher group", True, 1.0),)


def digests(tree: Path, steps: int, num_envs: int, pool_size: int) -> dict[str, dict]:
    """Return ``{case: {"digest", "cpu_ms_per_env_step"}}`` of ``tree``'s code (imported)."""
    sys.path.insert(0, str(tree))
    import torch

    from hlc.algorithms import TeacherStudentConfig, make_train_cfg
    from hlc.env import EnvConfig, LocoManipEnv
    from hlc.training.runner import HlcRunner
    from hlc.training.train import init_from

    torch.set_num_threads(1)
    out = {}
    for name, shipped, teachers in CASES:
        cfg = EnvConfig(
            num_envs=num_envs, workers=1, teacher_fraction=teachers, pool_size=pool_size
        )
        env = LocoManipEnv(cfg, device="cpu")
        torch.manual_seed(0)
        runner = HlcRunner(env, make_train_cfg(TeacherStudentConfig()), None, progress=False)
        if shipped:
            init_from(runner, tree / "hlc" / "assets" / "policy" / "latest.pt")
        obs = env.get_observations()
        h, cpu = hashlib.sha256(), 0.0
        with torch.inference_mode():
            torch.manual_seed(1)
            for _ in range(steps):
                actions = runner.alg.act(obs)
                t = time.process_time()
                obs, rew, done, _ = env.step(actions)
                cpu += time.process_time() - t
                for k in sorted(obs.keys()):
                    h.update(obs[k].numpy().tobytes())
                h.update(rew.numpy().tobytes())
                h.update(done.numpy().tobytes())
        out[name] = {
            "digest": h.hexdigest()[:16],
            "cpu_ms_per_env_step": 1e3 * cpu / (steps * num_envs),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", help="a commit to compare with (a temporary worktree)")
    parser.add_argument("--steps", type=int, default=40, help="env steps per case (>= 1)")
    parser.add_argument("--num-envs", type=int, default=16, help="envs per case (>= 2)")
    parser.add_argument("--pool-size", type=int, default=36, help="scenes in the pool (>= 1)")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results")
    parser.add_argument("--tree", type=Path, default=REPO, help=argparse.SUPPRESS)
    parser.add_argument("--json", type=Path, help=argparse.SUPPRESS)  # child: digests only
    args = parser.parse_args()
    for name, low in (("steps", 1), ("num_envs", 2), ("pool_size", 1)):
        if getattr(args, name) < low:
            parser.error(f"--{name.replace('_', '-')} must be >= {low}; got {getattr(args, name)}")
    base_rev = None
    if args.base is not None:
        try:
            base_rev = resolve(args.base, "--base")
        except ValueError as exc:
            parser.error(str(exc))
    if args.json is not None:  # the child run of --base
        result = digests(args.tree, args.steps, args.num_envs, args.pool_size)
        args.json.write_text(json.dumps(result))
        return
    base = None
    if base_rev is not None:
        with checkouts({"base": base_rev}, "digest_") as trees:
            out = trees["base"].parent / "base.json"
            cmd = [sys.executable, __file__, "--tree", str(trees["base"]), "--json", str(out)]
            cmd += ["--steps", str(args.steps), "--num-envs", str(args.num_envs)]
            cmd += ["--pool-size", str(args.pool_size)]
            subprocess.run(cmd, check=True, cwd=trees["base"])
            base = json.loads(out.read_text())
    new = digests(REPO, args.steps, args.num_envs, args.pool_size)
    head = git("rev-parse", "HEAD")
    dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    command = "python benchmarks/rollout_digest.py" + (f" --base {args.base}" if args.base else "")
    command += f" --steps {args.steps} --num-envs {args.num_envs} --pool-size {args.pool_size}"
    doc = {
        "command": command,
        "commit": head + ("+uncommitted" if dirty else ""),
        "base": base_rev,
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "cases": new,
        "base_cases": base,
    }
    md = [
        "# Rollout digests",
        "",
        f"`{command}` at `{doc['commit'][:8]}`"
        + (f" against `{base_rev[:8]}`" if base_rev else "")
        + f" on {doc['machine']['platform']}: SHA-256 of every step's observations, rewards"
        " and dones (first 16 hex digits); CPU ms per env-step (one thread, noisy).",
        "",
    ]
    if base is None:
        md += ["| case | digest | CPU ms / env-step |", "|---|---|---|"]
        for k, v in new.items():
            md.append(f"| {k} | `{v['digest']}` | {v['cpu_ms_per_env_step']:.2f} |")
    else:
        md += ["| case | base digest | digest | same | CPU ms / env-step: base, new |"]
        md += ["|---|---|---|---|---|"]
        for k, v in new.items():
            b = base[k]
            same = "yes" if b["digest"] == v["digest"] else "NO"
            md.append(
                f"| {k} | `{b['digest']}` | `{v['digest']}` | {same} |"
                f" {b['cpu_ms_per_env_step']:.2f}, {v['cpu_ms_per_env_step']:.2f} |"
            )
    sys.path.insert(0, str(REPO))
    from hlc.io import atomic_write_bytes, atomic_write_json

    results = args.out
    results.mkdir(parents=True, exist_ok=True)
    atomic_write_json(results / "rollout_digest.json", doc)
    atomic_write_bytes(results / "rollout_digest.md", ("\n".join(md) + "\n").encode())
    print("\n".join(md))


if __name__ == "__main__":
    main()
