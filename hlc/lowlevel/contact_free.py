"""ContactFreeCheck: whether any robot geom can touch the world in the next servo interval.

The kinematic low level's robot follows its servo ramps exactly while nothing touches it
(the servos are stiff, gravity-compensated and ideal), and an object resting on its
support stays where it is. Then MuJoCo's physics adds nothing over setting the joints
to the ramp's end, and :class:`~hlc.lowlevel.kinematic.KinematicLowLevel` skips it for
that interval; this check decides when.

MuJoCo's own collision detection answers it: with every robot geom's margin raised by
``margin + 0.75 * travel`` (``travel``: how far the geom's centre moves over the
interval), ``mj_collision`` lists a contact of a robot geom if any pair the
contype/conaffinity rule allows is that close, at the interval's start or at its end
configuration. Any point of a path of length ``L`` lies within ``L / 2`` of one of its
ends, and a joint-space ramp over at most 0.1 s moves a geom's centre along a path
shorter than 1.5 times its chord (arcs of at most ~0.1 rad), so a pair apart by more
than that at both ends stays apart in between. The free bodies (the object) must also
be at rest on a support: touching a static geom (the world's or a mocap body's, the
table) and slower than ``rest_speed``. One check costs ~20 us against ~0.3 ms of physics
for a 50 ms interval.
"""

from __future__ import annotations

import mujoco
import numpy as np


class ContactFreeCheck:
    """The contact-free test of one bound model (see the module docstring).

    Args:
        model: the scene (its robot geom margins are raised only inside :meth:`free`).
        robot_body: a body of the robot (its tree's geoms are the robot's).
        margin: clearance in [m] added to the robot geoms' contact margins.
        rest_speed: linear [m/s] (and ten times it in [rad/s]) speed below which a free
            body in contact with a static geom counts as at rest.
    """

    def __init__(
        self, model: mujoco.MjModel, robot_body: int, margin: float = 0.02, rest_speed: float = 0.01
    ) -> None:
        if not (np.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be finite and >= 0; got {margin}")
        if not (np.isfinite(rest_speed) and rest_speed > 0):
            raise ValueError(f"rest_speed must be finite and > 0; got {rest_speed}")
        self.model = model
        self.margin = float(margin)
        self.rest_speed = float(rest_speed)
        body = model.geom_bodyid
        root = model.body_rootid[body]
        robot = root == model.body_rootid[robot_body]
        weld = model.body_weldid[body]
        static = ((weld == 0) | (model.body_mocapid[weld] >= 0)) & ~robot
        colliding = (model.geom_contype | model.geom_conaffinity) != 0
        #: the robot's colliding geoms (ids)
        self.robot = np.flatnonzero(robot & colliding)
        self._margin0 = model.geom_margin[self.robot].copy()
        n = model.ngeom + 1  # contact.geom is -1 for flex contacts: the padded last row
        self._is_robot = np.zeros(n, bool)
        self._is_robot[self.robot] = True
        free = ~robot & ~static & colliding
        bodies = sorted({int(b) for b in root[free] if model.body_jntnum[b]})
        self._free_dofs = [(int(model.body_dofadr[b]), int(model.body_dofnum[b])) for b in bodies]
        # support[b, a]: geom a of free body b touches a static geom
        self._free_index = np.full(n, -1)
        for k, b in enumerate(bodies):
            self._free_index[np.flatnonzero(free & (root == b))] = k
        self._is_static = np.zeros(n, bool)
        self._is_static[:-1] = static
        self._n_free = len(bodies)

    def at_rest(self, data: mujoco.MjData) -> bool:
        """Return whether every free body is slower than ``rest_speed`` and supported.

        Supported: one of its geoms is in ``data``'s contact list with a static geom.
        """
        if not self._n_free:
            return True
        v = data.qvel
        for adr, n in self._free_dofs:
            if n >= 3 and np.abs(v[adr : adr + 3]).max() > self.rest_speed:
                return False
            if n >= 6 and np.abs(v[adr + 3 : adr + 6]).max() > 10.0 * self.rest_speed:
                return False
        if data.ncon == 0:
            return False
        g = data.contact.geom
        a, b = g[:, 0], g[:, 1]
        # supported[k]: free body k touches a static geom; non-free geoms (index -1) mark
        # the spare last entry (a mask: np.unique costs ~10 us)
        supported = np.zeros(self._n_free + 1, bool)
        supported[self._free_index[a[self._is_static[b]]]] = True
        supported[self._free_index[b[self._is_static[a]]]] = True
        return bool(supported[:-1].all())

    def touching(self, data: mujoco.MjData, margins: np.ndarray) -> bool:
        """Return whether ``mj_collision`` at ``data``'s kinematics finds a robot contact.

        ``margins`` (per robot geom, [m]) are added to the robot geoms' own margins for
        this one collision pass; ``data.contact`` then holds its (inflated) contacts until
        the next ``mj_forward``/``mj_step``.
        """
        m = self.model
        m.geom_margin[self.robot] = self._margin0 + margins
        try:
            mujoco.mj_collision(m, data)
        finally:
            m.geom_margin[self.robot] = self._margin0
        if data.ncon == 0:
            return False
        return bool(self._is_robot[data.contact.geom].any())

    def margins(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """Return the per robot geom margin of a move from ``start`` to ``end`` (centres)."""
        travel = np.sqrt(((end - start) ** 2).sum(axis=1))
        return self.margin + 0.75 * travel
