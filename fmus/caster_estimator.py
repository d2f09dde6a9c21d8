"""FMU ``CasterEstimator``: the two caster angles from the rear wheels' speeds or angles (TCST 2011)."""

from typing import Any

from wcfmi.fmi import ModelSlave
from wcfmi.models.caster import CasterEstimator as CasterModel
from wcfmi.models.caster import CasterParams


class CasterEstimator(ModelSlave):
    """Rear wheel speeds (or angles) in; caster angles and caster wheel spins out."""

    model = CasterModel
    parameters = CasterParams
    description = "Open-loop caster orientation estimator fed by the rear wheels' kinematics (exact step)"

    def initial_state(self, model: Any, inputs: Any) -> tuple[float, ...]:
        """The casters at ``phi_L0``, ``phi_R0``; the angle feed's first difference from the angles set now."""
        state: tuple[float, ...] = model.initial_state(theta_L=inputs.theta_L, theta_R=inputs.theta_R)
        return state
