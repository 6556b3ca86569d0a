"""The high-level loco-manipulation environment (an rsl-rl ``VecEnv``)."""

from hlc.env.config import EnvConfig, RewardConfig
from hlc.env.episode import EpisodeSpec, default_sampler
from hlc.env.loco_manip_env import NUM_ACTIONS, OUTCOMES, LocoManipEnv
from hlc.env.observations import PRIVILEGED_TERMS, ObsTerm, RobotSnapshot, group_dim
from hlc.env.scene_pool import PoolEntry, ScenePool

__all__ = [
    "NUM_ACTIONS",
    "OUTCOMES",
    "PRIVILEGED_TERMS",
    "EnvConfig",
    "EpisodeSpec",
    "LocoManipEnv",
    "ObsTerm",
    "PoolEntry",
    "RewardConfig",
    "RobotSnapshot",
    "ScenePool",
    "default_sampler",
    "group_dim",
]
