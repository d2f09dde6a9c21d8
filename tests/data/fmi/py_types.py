"""FMU ``PyTypes``: every type pythonfmu has (Real, Integer, Boolean, String) in and out, as types.c computes them.

y_r = 2 u_r + t, y_i = u_i + 3 n, y_b = u_b xor (n odd), y_s = u_s followed by n (t the last step's start,
n the steps done).
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String


class PyTypes(Fmi2Slave):
    """Feedthrough of the four pythonfmu types, with a step counter."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u_r, self.u_i, self.u_b, self.u_s = 0.5, 7, True, "u"
        self.n, self.t = 0, 0.0
        self._outputs()
        for kind, name in ((Real, "u_r"), (Integer, "u_i"), (Boolean, "u_b"), (String, "u_s")):
            options = {} if kind is Real else {"variability": Fmi2Variability.discrete}
            self.register_variable(kind(name, causality=Fmi2Causality.input, **options))
        for kind, name in ((Real, "y_r"), (Integer, "y_i"), (Boolean, "y_b"), (String, "y_s")):
            options = {} if kind is Real else {"variability": Fmi2Variability.discrete}
            self.register_variable(kind(name, causality=Fmi2Causality.output, initial=Fmi2Initial.exact, **options))

    def _outputs(self):
        self.y_r = 2.0 * self.u_r + self.t
        self.y_i = self.u_i + 3 * self.n
        self.y_b = bool(self.u_b) ^ bool(self.n % 2)
        self.y_s = f"{self.u_s}{self.n}"

    def exit_initialization_mode(self):
        self._outputs()

    def do_step(self, current_time, step_size):
        self.n += 1
        self.t = current_time
        self._outputs()
        return True
