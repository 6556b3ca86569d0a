"""ContactForceTask: regularize contact forces toward a reference."""

from __future__ import annotations

import numpy as np

from wbc_qp.exceptions import ConfigurationError


class ContactForceTask:
    """Objective ``weight * sum_c |f_c - f_ref_c|^2`` over the active contacts' forces.

    By default each active contact's reference is an equal share of the robot's weight
    (``m g / n_active`` along +z), which spreads load evenly and keeps the QP strictly
    convex in the forces.

    Args:
        weight: weight (>= 0); 0 disables the task.
        total_mass: robot mass in [kg] for the default reference.
        gravity: gravity magnitude in [m/s^2].
    """

    def __init__(
        self, weight: float = 1e-4, total_mass: float = 0.0, gravity: float = 9.81
    ) -> None:
        if not np.isfinite(weight) or weight < 0:
            raise ConfigurationError(f"weight must be finite and >= 0; got {weight}")
        self.weight = float(weight)
        self.total_mass = float(total_mass)
        self.gravity = float(gravity)
        self.references: dict[str, np.ndarray] = {}

    def set_weight(self, weight: float) -> None:
        """Change the weight."""
        if not np.isfinite(weight) or weight < 0:
            raise ConfigurationError(f"weight must be finite and >= 0; got {weight}")
        self.weight = float(weight)

    @property
    def enabled(self) -> bool:
        """Whether the weight is positive."""
        return self.weight > 0

    def reference(self, contact: str, n_active: int) -> np.ndarray:
        """Return the force reference (3,) in [N] of ``contact`` among ``n_active``."""
        if contact in self.references:
            return self.references[contact]
        return np.array([0.0, 0.0, self.total_mass * self.gravity / max(n_active, 1)])
