"""The config a run saved (``config.json``), read back into its typed dataclasses."""

from __future__ import annotations

import dataclasses
import json
import typing
from pathlib import Path

from hlc.algorithms import TeacherStudentConfig
from hlc.env import EnvConfig, RewardConfig

CONFIG_FILE = "config.json"

#: Fields added after runs had saved their configs, with the value those runs ran with: a
#: saved config that lacks one reads back as it ran (evaluated, played, resumed), not with
#: today's default.
ADDED_FIELDS: dict[type, dict[str, object]] = {RewardConfig: {"body_contact": 0.0}}


def _build(cls, data: dict):
    """Rebuild a (nested, frozen) config dataclass from its saved JSON form."""
    hints = typing.get_type_hints(cls)
    kwargs = {}
    added = ADDED_FIELDS.get(cls, {})
    for f in dataclasses.fields(cls):
        if f.name not in data:
            if f.name in added:
                kwargs[f.name] = added[f.name]
            continue
        value, hint = data[f.name], hints[f.name]
        if dataclasses.is_dataclass(hint):
            value = _build(hint, value)
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[f.name] = value
    return cls(**kwargs)


def load_run_config(checkpoint: Path) -> tuple[EnvConfig, TeacherStudentConfig, dict]:
    """Return the env and algorithm configs saved next to ``checkpoint`` (and the whole record)."""
    path = Path(checkpoint)
    folder = path if path.is_dir() else path.parent
    record = json.loads((folder / CONFIG_FILE).read_text())
    cfg = record["config"]
    env_data = dict(cfg["env"])
    env_data["rewards"] = _build(RewardConfig, env_data.get("rewards", {}))
    env = _build(EnvConfig, {k: v for k, v in env_data.items() if k != "rewards"})
    env = dataclasses.replace(env, rewards=env_data["rewards"])
    return env, _build(TeacherStudentConfig, cfg["algo"]), record
