"""Per-episode physical randomization written into a copy of a compiled scene's model."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from robots.b1z1 import constants as c
from robots.b1z1.model import Scene, foot_geom_ids


@dataclass(frozen=True)
class EpisodeParams:
    """The physical parameters drawn for one episode."""

    friction_scale: float
    base_mass_scale: float
    com_offset: tuple[float, float, float]
    table_height: float
    """Table-top height in [m] above the ground; below ``NO_TABLE`` the table is removed."""


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise ValueError(f"the scene has no {kind.name[6:].lower()} named {name!r}")
    return i


def randomized_model(
    scene: Scene, params: EpisodeParams, into: mujoco.MjModel | None = None
) -> mujoco.MjModel:
    """Return a copy of ``scene.model`` with ``params``' physics applied.

    The pooled model is untouched. (The table height is set on the data:
    :func:`hlc.env.scene_pool.set_table_height`.)

    Friction scales the sliding friction of every static colliding geom (terrain, table),
    the object's geoms and the feet; the trunk's mass and inertia scale together and its
    centre of mass moves by ``com_offset`` in [m] (trunk frame).

    ``into``: an earlier copy of ``scene.model`` (from this function) to reuse instead of
    copying anew (~0.4 ms): the randomized fields are rewritten from the pooled model's,
    so the result is the same as a fresh copy's. Derived constants are not: call
    ``mujoco.mj_setConst`` after, as after any mass change.
    """
    src = scene.model
    if into is None:
        m = copy.copy(src)
    else:
        m = into
        if m is src or (m.nbody, m.ngeom) != (src.nbody, src.ngeom):
            raise ValueError("into must be an earlier randomized_model copy of scene.model")
        for name in _RANDOMIZED:
            getattr(m, name)[:] = getattr(src, name)
    base = _id(m, mujoco.mjtObj.mjOBJ_BODY, c.BASE_BODY)
    m.body_mass[base] *= params.base_mass_scale
    m.body_inertia[base] *= params.base_mass_scale
    m.body_ipos[base] += np.asarray(params.com_offset)
    colliding = (m.geom_contype | m.geom_conaffinity) != 0
    static = m.body_weldid[m.geom_bodyid] == 0
    obj_body = scene.info.object_body if scene.info is not None else None
    on_obj = np.zeros(m.ngeom, bool)
    if obj_body is not None:
        obj = _id(m, mujoco.mjtObj.mjOBJ_BODY, obj_body)
        on_obj = m.geom_bodyid == obj
    is_foot = np.isin(np.arange(m.ngeom), foot_geom_ids(m))
    geoms = np.flatnonzero(colliding & (static | on_obj | is_foot))
    m.geom_friction[geoms, 0] *= params.friction_scale
    return m


#: The model fields :func:`randomized_model` writes (restored before reusing a copy).
_RANDOMIZED = ("body_mass", "body_inertia", "body_ipos", "geom_friction")


def draw_params(
    rng: np.random.Generator,
    friction_range: tuple[float, float],
    base_mass_range: tuple[float, float],
    com_offset: float,
    table_height_range: tuple[float, float],
) -> EpisodeParams:
    """Draw uniformly from the ranges (same generator state, same parameters)."""
    return EpisodeParams(
        float(rng.uniform(*friction_range)),
        float(rng.uniform(*base_mass_range)),
        tuple(float(x) for x in rng.uniform(-com_offset, com_offset, 3)),
        float(rng.uniform(*table_height_range)),
    )
