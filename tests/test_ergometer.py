"""The ergometer wired in Python: the loop renders the virtual chair (models.md §3).

The demo command (``wcfmi run``) is tested in test_master.py, on the session's SSP copy.
"""

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from wcfmi import ergometer
from wcfmi.models.compensator import CompensatorParams
from wcfmi.models.merit import tracking_error
from wcfmi.models.propulsion.synthetic import SyntheticUser


@pytest.fixture(scope="module")
def demo_run():
    return ergometer.run(stop_time=8.0, scenario=ergometer.turning_scenario(8.0))


def errors(run):
    r = run.result
    return [tracking_error(r[f"plant.omega_{s}"], r[f"chair.omega_{s}"]) for s in "LR"]


def test_the_loop_renders_the_virtual_chair(demo_run):
    # The paper: 0.9 % RMS tracking error. Measured here ~0.08 % with compensation.
    r = demo_run.result
    assert max(errors(demo_run)) < 0.009
    assert r["chair.v"].max() > 0.5 and r["chair.omega"].max() > 0.1, "the run must roll and turn"
    assert np.all(r["plant.sat_L"] == 0.0) and np.all(r["plant.sat_R"] == 0.0)


def test_without_compensation_the_rendering_is_clearly_worse(demo_run):
    plain = CompensatorParams(tau_v=CompensatorParams().tau_f, k_M=0.0, I_dev=0.0, T_c=0.0, b_v=0.0)
    worse = ergometer.run(ergometer.ErgometerSetup(compensator=plain), stop_time=8.0,
                          scenario=ergometer.turning_scenario(8.0))
    assert min(errors(worse)) > 5 * max(errors(demo_run))


def test_jacobi_adds_a_delay_per_link():
    # A user without hand impedance (a pure moment source): Jacobi's extra step of delay per link changes the
    # trajectory by little (< 2 % of the speed).
    setup = ergometer.ErgometerSetup(hand=None)
    runs = [ergometer.run(setup, stop_time=6.0, algorithm=a).result for a in ("gauss-seidel", "jacobi")]
    a, b = runs[0]["chair.v"], runs[1]["chair.v"]
    assert not np.array_equal(a, b)
    assert np.max(np.abs(a - b)) < 0.02 * np.max(np.abs(a))


def test_the_plant_applies_the_hand_so_jacobi_renders_as_gauss_seidel(demo_run):
    # The hand's affine form M_free − K_h θ − B_h ω − I_h ω̇ applied by the plant with its own wheel (models.md §3,
    # (P4)): the stiff hand-rim loop no longer runs through the master, whose Jacobi coupling made it oscillate
    # (before: 11 % tracking error, hand moments past 130 N.m). Jacobi renders as well and moves the chair as far.
    jacobi = ergometer.run(stop_time=8.0, scenario=ergometer.turning_scenario(8.0), algorithm="jacobi")
    assert max(errors(jacobi)) < 0.009
    assert np.std(np.diff(jacobi.result["user.M_L"])) < 1.5 * np.std(np.diff(demo_run.result["user.M_L"]))
    assert jacobi.result["chair.x"][-1] == pytest.approx(demo_run.result["chair.x"][-1], rel=0.01)
    explicit = [c for c in ergometer.CONNECTIONS if c[0] == "user" and c[2] == "plant"]
    assert sorted(c[1] for c in explicit) == ["B_h_L", "B_h_R", "I_h_L", "I_h_R", "K_h_L", "K_h_R", "M_free_L",
                                              "M_free_R", "theta_ref_L", "theta_ref_R"]


class AbsoluteForm:
    """The synthetic user with its affine form referred to the wheel's total angle (the convention before issue 22):
    M_free + K_h θ_ref, θ_ref = 0: the same (P4) rewritten, for a comparison only."""

    def __init__(self, user: SyntheticUser) -> None:
        self.user = user
        self.Inputs, self.Outputs, self.INPUTS, self.OUTPUTS = user.Inputs, user.Outputs, user.INPUTS, user.OUTPUTS
        names = user.Outputs._fields
        self._at = [names.index(f"{n}_{s}") for s in "LR" for n in ("M_free", "K_h", "theta_ref")]

    def initial_state(self) -> Any:
        return self.user.initial_state()

    def outputs(self, state: Any) -> Any:
        y = list(self.user.outputs(state))
        for free, stiffness, onset in (self._at[:3], self._at[3:]):
            y[free], y[onset] = y[free] + y[stiffness] * y[onset], 0.0
        return self.Outputs(*y)

    def step(self, state: Any, inputs: tuple[float, ...], h: float, t: float) -> tuple[Any, Any]:
        state, _ = self.user.step(state, inputs, h, t)
        return state, self.outputs(state)


@dataclass(frozen=True)
class AbsoluteSetup(ergometer.ErgometerSetup):
    def models(self) -> dict[str, ergometer.Stepper]:
        models = super().models()
        user = models["user"]
        assert isinstance(user, SyntheticUser)
        models["user"] = AbsoluteForm(user)
        return models


def test_the_hands_free_moment_is_bounded_and_the_demo_unchanged(demo_run):
    # Issue 22: referred to the wheel's total angle the free term M_free grew with the distance (past 1600 N.m in
    # 20 s overground); the spring referred to the hand's planned angle (P4), it stays within the hand moment's
    # range, and the demo's speeds and moments are the old convention's to rounding (measured equal to the bit over
    # these 8 s: the plant's rounding stays below an encoder count).
    r = demo_run.result
    old = ergometer.run(AbsoluteSetup(), stop_time=8.0, scenario=ergometer.turning_scenario(8.0)).result
    for s in "LR":
        peak = np.max(np.abs(r[f"user.M_{s}"]))
        assert np.max(np.abs(r[f"user.M_free_{s}"])) < 1.5 * peak
        assert np.max(np.abs(old[f"user.M_free_{s}"])) > 10.0 * peak          # what it was after 8 s
        for name in (f"user.M_{s}", f"plant.omega_{s}", f"chair.omega_{s}"):
            np.testing.assert_allclose(r[name], old[name], rtol=0.0, atol=1e-9 * np.max(np.abs(old[name])))
    for name in ("chair.v", "chair.x", "chair.y"):
        np.testing.assert_allclose(r[name], old[name], rtol=0.0, atol=1e-9 * np.max(np.abs(old[name])))


def test_the_user_feels_the_virtual_chair_not_the_rollers(demo_run):
    # The real wheel (plant) turns as the virtual chair's wheel: same angle travelled to within 1 %.
    r = demo_run.result
    for s in "LR":
        assert r[f"plant.theta_{s}"][-1] == pytest.approx(r[f"chair.theta_{s}"][-1], rel=0.01)


def test_bad_algorithm_is_refused():
    with pytest.raises(ValueError, match="algorithm = 'euler'"):
        ergometer.run(stop_time=0.01, algorithm="euler")
