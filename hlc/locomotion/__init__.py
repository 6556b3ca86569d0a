"""The learned low level: observation layout, gait clock, policy, DAgger from wbc_qp.

- :mod:`~hlc.locomotion.observations`: the named observation/action terms;
- :class:`~hlc.locomotion.gait_clock.GaitClock`: wbc_qp's stand/trot schedule;
- :class:`~hlc.locomotion.policy.LocomotionPolicy` and :func:`load_policy`;
- :mod:`~hlc.locomotion.expert` (the QP as teacher), :mod:`~hlc.locomotion.dagger`
  (data collection), :mod:`~hlc.locomotion.train` (``hlc train-lowlevel``),
  :mod:`~hlc.locomotion.evaluate` (command tracking of any low level).

The backends that run the policy are ``hlc.lowlevel.rl`` (``rl``) and
``hlc.lowlevel.qp_rl`` (``qp+rl``). This package's ``__init__`` imports only modules
that do not import ``hlc.lowlevel`` (which imports them).
"""

from hlc.locomotion.gait_clock import CLOCK_DIM, GaitClock, clock_features
from hlc.locomotion.observations import (
    ACTION_SCALE,
    VARIANTS,
    action_dim,
    build_observation,
    observation_dim,
    observation_terms,
)
from hlc.locomotion.policy import LocomotionPolicy, check_layout, load_policy

__all__ = [
    "ACTION_SCALE",
    "CLOCK_DIM",
    "VARIANTS",
    "GaitClock",
    "LocomotionPolicy",
    "action_dim",
    "build_observation",
    "check_layout",
    "clock_features",
    "load_policy",
    "observation_dim",
    "observation_terms",
]
