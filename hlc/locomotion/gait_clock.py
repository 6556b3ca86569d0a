"""GaitClock: wbc_qp's gait schedule, run without the controller, as policy inputs.

The learned low level walks to the same clock as the QP controller it imitates: a
:class:`wbc_qp.locomotion.GaitScheduler` holding wbc_qp's stand and trot gaits
(:func:`wbc_qp.controllers.b1z1_config`'s period, duty and force ramp), switched by the
controller's rule (:meth:`LeggedManipulatorController._update_gait`): trot as soon as
``|v_x|`` or ``|yaw_rate|`` exceeds 0.02, stand after 0.5 s without such a command. So
the clock an ``rl`` backend runs on its own equals, tick for tick, the one in the
expert's controller (``tests/hlc/test_locomotion.py`` checks it), and the ``qp+rl``
backend can hand the QP's schedule to the policy and back.

:func:`clock_features` turns a scheduler into :data:`CLOCK_DIM` numbers per tick: for
each leg (``FL, FR, RL, RR``) whether it is scheduled in contact, its swing phase, its
stance phase and its contact-force ramp, then whether the trot runs.
"""

from __future__ import annotations

import copy

import numpy as np

from wbc_qp.controllers import b1z1_config
from wbc_qp.locomotion.gait import Gait
from wbc_qp.locomotion.gait_scheduler import GaitScheduler

#: Command magnitude above which the robot trots (the controller's rule), [m/s] / [rad/s].
MOVING_THRESHOLD = 0.02
#: Time without a moving command before the trot stops, [s] (the controller's rule).
IDLE_TIME = 0.5
#: Features per tick: 4 legs x (contact, swing phase, stance phase, force ramp) + trot.
CLOCK_DIM = 17


def clock_features(gait: GaitScheduler) -> np.ndarray:
    """Return the :data:`CLOCK_DIM` clock features of ``gait``'s current state."""
    out = np.empty(CLOCK_DIM)
    for i, leg in enumerate(gait.legs):
        out[4 * i : 4 * i + 4] = (
            float(gait.in_contact(leg)),
            gait.swing_phase(leg),
            gait.stance_phase(leg),
            gait.force_scale(leg),
        )
    out[16] = float(gait.gait.name == "trot")
    return out


class GaitClock:
    """wbc_qp's B1 stand/trot schedule advanced by the command, as the controller does."""

    def __init__(self) -> None:
        cfg = b1z1_config()
        legs = tuple(cfg.feet)
        gaits = [Gait.stand(legs), Gait.trot(cfg.trot_pairs, period=cfg.gait_period, duty=cfg.duty)]
        self.scheduler = GaitScheduler(gaits, "stand", ramp_duration=cfg.contact_ramp)
        self._idle_time = 0.0

    def update(self, v_x: float, yaw_rate: float, dt: float) -> np.ndarray:
        """Advance by ``dt`` [s] under the command; return the new :func:`clock_features`."""
        gait = self.scheduler
        moving = abs(v_x) > MOVING_THRESHOLD or abs(yaw_rate) > MOVING_THRESHOLD
        self._idle_time = 0.0 if moving else self._idle_time + dt
        if moving and gait.gait.name != "trot":
            gait.request_gait("trot")
        elif self._idle_time > IDLE_TIME and gait.gait.name != "stand":
            gait.request_gait("stand")
        gait.update(dt)
        return clock_features(gait)

    def features(self) -> np.ndarray:
        """Return the clock features of the current state (no time advance)."""
        return clock_features(self.scheduler)

    def take_over(self, scheduler: GaitScheduler, idle_time: float) -> None:
        """Continue from another schedule (a controller's ``gait`` and ``_idle_time``)."""
        # Gaits are immutable; the scheduler's own state is floats and dicts of floats
        new = copy.copy(scheduler)
        for name, value in vars(scheduler).items():
            if isinstance(value, dict):
                setattr(new, name, dict(value))
        self.scheduler = new
        self._idle_time = float(idle_time)

    @property
    def idle_time(self) -> float:
        """Time in [s] since the last moving command."""
        return self._idle_time
