"""FMU ``Biofeedback``: haptic biofeedback per side, M_eff = Mz - M_BF (MEF target and intensity tables)."""

from typing import Any

from wcfmi.fmi import ModelSlave, Variable
from wcfmi.fmi.description import default_display_unit
from wcfmi.models.biofeedback import Biofeedback as BiofeedbackModel
from wcfmi.models.biofeedback import BiofeedbackParams, BiofeedbackTables


class Biofeedback(ModelSlave):
    """Instrumented-wheel signals in; effective and biofeedback moments, MEF, FEF and push angle out."""

    model = BiofeedbackModel
    parameters = BiofeedbackParams
    description = "Haptic biofeedback on the moment effectiveness (MEF) of each push, per side"

    @classmethod
    def extra_variables(cls) -> tuple[Variable, ...]:
        """The tables MEF_T(θ_p) and ε(θ_p) as scalar nodes (theta_T_0 ... MEF_T_0 ... theta_eps_0 ... eps_0 ...)."""
        return tuple(Variable(name, "parameter", "Real", unit, description, value, low, high,
                              default_display_unit(unit))
                     for name, value, unit, description, low, high in BiofeedbackTables().nodes())

    def make_model(self, params: Any) -> Any:
        """The biofeedback with the tables of the node parameters (validated: a bad node is an Error)."""
        names = [node[0] for node in BiofeedbackTables().nodes()]
        tables = BiofeedbackTables.from_nodes({name: float(self.value(name)) for name in names})
        return BiofeedbackModel(params, tables=tables)

    def initial_state(self, model: Any, inputs: tuple[float, ...]) -> tuple[float, ...]:
        """The state holding the outputs of the inputs set at initialization (a push may be under way)."""
        state: tuple[float, ...] = model.initial_state_for(inputs)
        return state
