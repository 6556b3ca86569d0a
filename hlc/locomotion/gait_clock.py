"""GaitClock: wbc_qp's gait schedule, run without the controller, as policy inputs.

The learned low level walks to the same clock as the QP controller it imitates: a
:class:`wbc_qp.locomotion.GaitSwitch` with wbc_qp's stand and trot gaits
(:func:`wbc_qp.controllers.b1z1_config`'s period, duty and force ramp) and its rule (trot
as soon as ``|v_x|`` or ``|yaw_rate|`` exceeds 0.02, stand after 0.5 s without such a
command), the same class the controller runs (its ``gait_switch``). So the clock an ``rl``
backend runs on its own equals, tick for tick, the one in the expert's controller
(``tests/hlc/test_locomotion.py`` checks it), and the ``qp+rl`` backend hands the QP's
schedule to the policy and back (:meth:`GaitClock.take_over`, ``GaitSwitch.take_over``).

:func:`clock_features` turns a scheduler into :data:`CLOCK_DIM` numbers per tick: for
each leg (``FL, FR, RL, RR``) whether it is scheduled in contact, its swing phase, its
stance phase and its contact-force ramp, then whether the trot runs.
"""

from __future__ import annotations

import numpy as np

from wbc_qp.controllers import b1z1_config
from wbc_qp.locomotion import Gait, GaitScheduler, GaitSwitch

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


def b1_gait_switch() -> GaitSwitch:
    """Return the B1's stand/trot :class:`GaitSwitch` as wbc_qp's controller builds it."""
    cfg = b1z1_config()
    trot = Gait.trot(cfg.trot_pairs, period=cfg.gait_period, duty=cfg.duty)
    return GaitSwitch(Gait.stand(tuple(cfg.feet)), trot, ramp_duration=cfg.contact_ramp)


class GaitClock:
    """wbc_qp's B1 stand/trot schedule advanced by the command, as the controller does."""

    def __init__(self) -> None:
        #: the schedule and its switching rule
        self.switch = b1_gait_switch()

    @property
    def scheduler(self) -> GaitScheduler:
        """The gait schedule (contact state, phases, force ramps)."""
        return self.switch.scheduler

    @property
    def idle_time(self) -> float:
        """Time in [s] since the last moving command."""
        return self.switch.idle_time

    def update(self, v_x: float, yaw_rate: float, dt: float) -> np.ndarray:
        """Advance by ``dt`` [s] under the command; return the new :func:`clock_features`."""
        self.switch.update(v_x, yaw_rate, dt)
        return clock_features(self.switch.scheduler)

    def features(self) -> np.ndarray:
        """Return the clock features of the current state (no time advance)."""
        return clock_features(self.switch.scheduler)

    def take_over(self, other: GaitSwitch) -> None:
        """Continue from another owner's schedule (a controller's ``gait_switch``)."""
        self.switch.take_over(other)
