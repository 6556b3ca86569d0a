"""Conventions shared by every MuJoCo model this package builds.

Collision filtering (MuJoCo collides two geoms when ``contype1 & conaffinity2`` or
``contype2 & conaffinity1`` is non-zero):

- robot geoms: ``contype=ROBOT_CONTYPE``, ``conaffinity=ROBOT_CONAFFINITY`` - they touch
  the world and objects but never each other (self-collision is off; the joint limits
  keep the legs apart in the poses we use);
- world geoms (terrain, table) and objects: ``contype=WORLD_CONTYPE``,
  ``conaffinity=WORLD_CONAFFINITY`` - they touch each other and the robot.

Geom groups (what the depth cameras see and what the renderer shows):

- ``GROUP_WORLD`` terrain and table, ``GROUP_OBJECT`` the manipulated object,
  ``GROUP_ROBOT`` the robot's collision primitives: all three are ray-cast by the depth
  cameras;
- ``GROUP_ROBOT_BODY`` robot collision geometry the cameras can never see from where they
  are mounted (the B1's trunk and legs): not ray-cast, which halves a depth image's cost;
  the renderer must enable this group to draw it (see :data:`RENDER_GROUPS`);
- ``GROUP_VISUAL`` non-colliding decoration, ``GROUP_HIDDEN`` inactive placeholders:
  never ray-cast.
"""

from __future__ import annotations

import numpy as np

ROBOT_CONTYPE = 2
ROBOT_CONAFFINITY = 1
WORLD_CONTYPE = 1
WORLD_CONAFFINITY = 3

GROUP_WORLD = 0
GROUP_OBJECT = 1
GROUP_ROBOT = 2
GROUP_VISUAL = 3
GROUP_ROBOT_BODY = 4
GROUP_HIDDEN = 5

#: Geom groups the depth cameras ray-cast (MuJoCo's ``geomgroup`` mask, 6 entries).
RAYCAST_GROUPS = np.array([1, 1, 1, 0, 0, 0], dtype=np.uint8)

#: Geom groups an offscreen render should draw (MjvOption.geomgroup).
RENDER_GROUPS = np.array([1, 1, 1, 0, 1, 0], dtype=np.uint8)

#: Gravity in [m/s^2], the same in Pinocchio and MuJoCo.
GRAVITY = np.array([0.0, 0.0, -9.81])
