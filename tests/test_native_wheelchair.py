"""The native Wheelchair kernel (native/c/wheelchair.c) against the Python model, step by step (models.md §2).

The oracle is the Python model as an FMU runs it: its pure source (an FMU carries the sources, not the mypyc
binaries, which test_compiled holds equal to them), loaded here as a private module so that this test can count
which branches of the step (fast path, Newton, line search, saturated or smooth resistances) the randomized runs
reach. Physical checks of tests/test_wheelchair.py (K5, K6, K7, no creep, stiction) run through the kernel too,
so that a kernel bug shows as physics, not only as a mismatch.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.util
import math
import sys
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import wcfmi.models
from wcfmi.errors import InputError, ParameterError
from wcfmi.native.kernel import KernelLibrary
from wcfmi.native.layout import Layout, NativeBuildError, fmu_class, layout_of_fmu

REPO = Path(__file__).resolve().parents[1]
STEPS = 1000
RTOL = ATOL = 1e-12


def _pure_wheelchair() -> ModuleType:
    """wcfmi/models/wheelchair.py run from its source as a module of its own (its imports are wcfmi's)."""
    name = "wcfmi_pure_wheelchair_for_native_test"
    spec = importlib.util.spec_from_file_location(name, Path(wcfmi.models.__file__).parent / "wheelchair.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


PURE = _pure_wheelchair()
FIELDS = {f.name: f for f in dataclasses.fields(PURE.ChairParams)}


@pytest.fixture(scope="module")
def layout() -> Layout:
    return layout_of_fmu(fmu_class(REPO / "fmus" / "wheelchair.py"))


@pytest.fixture(scope="module")
def kernel(layout: Layout) -> Iterator[KernelLibrary]:
    """One compiled kernel for the module; each test sets its parameters."""
    lib = KernelLibrary(layout, kernel_params(layout, {}))
    yield lib
    lib.close()


def kernel_params(layout: Layout, values: dict[str, Any]) -> list[float]:
    """The params struct of ``values`` (defaults for the rest), the model as its choice index."""
    p = PURE.ChairParams(**values)
    return [float(layout.choices[v.name].index(getattr(p, v.name))) if v.name in layout.choices
            else float(getattr(p, v.name)) for v in layout.params]


# --- strategies: parameters across their declared ranges --------------------------------------------------------

# The declared ranges are open above (m > 0 kg, ...): each field is drawn over a span of real chairs and users and
# beyond, inside its declared range (checked by test_spans_lie_in_the_declared_ranges), the closed lower bounds
# themselves included (x_G = 0, I_w = 0, mu_r = 0, CdA = 0, c_s = 0, ...: hypothesis draws the ends often).
# "log" spans are drawn log-uniform. x_G is drawn as a fraction of x_s - d (ChairParams.check: x_G <= x_s - d), h_max
# from the step (below).
SPANS: dict[str, tuple[float, float, bool]] = {
    "m": (20.0, 300.0, False), "J_G": (0.5, 30.0, False), "I_w": (0.0, 0.5, False), "r": (0.1, 0.45, False),
    "r_h": (0.08, 0.45, False), "b": (0.12, 0.45, False), "x_s": (0.15, 0.9, False), "y_s": (0.0, 0.45, False),
    "d": (0.005, 0.15, False), "r_c": (0.02, 0.15, False), "mu_r": (0.0, 0.06, False),
    "mu_c": (0.0, 0.12, False), "CdA": (0.0, 1.2, False), "rho": (0.0, 1.5, False), "c_s": (0.0, 0.1, False),
    "g": (1.0, 25.0, False), "v_eps": (1e-6, 3e-2, True), "v0": (-3.0, 3.0, False), "omega0": (-3.0, 3.0, False),
    "x0": (-50.0, 50.0, False), "y0": (-50.0, 50.0, False), "psi0": (-10.0, 10.0, False),
}
H_SPAN = (1e-4, 2e-2)
H_MAX_SPAN = (1e-4, 5e-2)  # and at least h/4: a step is cut into at most 4 sub-steps, to keep the run short


def _in_declared_range(name: str, lo: float, hi: float) -> bool:
    meta = FIELDS[name].metadata
    return ((meta["gt"] is None or lo > meta["gt"]) and (meta["ge"] is None or lo >= meta["ge"])
            and (meta["lt"] is None or hi < meta["lt"]) and (meta["le"] is None or hi <= meta["le"]))


def _log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(math.log(lo), math.log(hi)).map(lambda z: min(max(math.exp(z), lo), hi))


def _log_between(draw: st.DrawFn, lo: float, hi: float) -> float:
    """A log-uniform draw in [lo, hi] whose bounds depend on earlier draws."""
    return min(max(lo * (hi / lo) ** draw(UNIT), lo), hi)


# Strategies are built once: hypothesis spends more on a strategy made anew for each draw than on the draw.
UNIT = st.floats(0.0, 1.0)
SPAN_DRAWS = {name: _log_uniform(lo, hi) if log else st.floats(lo, hi) for name, (lo, hi, log) in SPANS.items()}
MODEL_DRAW = st.sampled_from(FIELDS["dynamics"].metadata["choices"])
X_G_FRACTION = st.one_of(st.just(0.0), st.just(1.0), UNIT)
SLOPE_DRAW = st.one_of(st.just(0.0), st.floats(-0.3, 0.3),
                       st.floats(-math.pi / 2, math.pi / 2, exclude_min=True, exclude_max=True))
H_MAX_KIND = st.sampled_from(("h", "shorter", "longer"))


@st.composite
def chair_values(draw: st.DrawFn, h: float) -> dict[str, Any]:
    """A dict of every ChairParams field, for a run of steps h."""
    values: dict[str, Any] = {name: draw(strategy) for name, strategy in SPAN_DRAWS.items()}
    values["dynamics"] = draw(MODEL_DRAW)
    values["d"] = min(values["d"], 0.5 * values["x_s"])  # ChairParams.check: the contacts ahead of O, d < x_s
    values["x_G"] = (values["x_s"] - values["d"]) * draw(X_G_FRACTION)
    values["slope"] = draw(SLOPE_DRAW)
    if draw(st.booleans()):  # half the runs start at rest
        values.update(v0=0.0, omega0=0.0)
    if values["dynamics"] == "WSL":  # ChairParams.check: the straight-line model has no yaw
        values["omega0"] = 0.0
    kind, shortest = draw(H_MAX_KIND), max(H_MAX_SPAN[0], h / 4)
    values["h_max"] = (h if kind == "h" else _log_between(draw, shortest, max(shortest, h)) if kind == "shorter"
                       else _log_between(draw, h, H_MAX_SPAN[1]))
    return values


# --- strategies: hand moments and caster angles -----------------------------------------------------------------

Series = list[tuple[float, float, float, float]]


def breakaway(values: dict[str, Any]) -> tuple[float, float]:
    """(hand moment on each wheel that balances the slope [N.m], the total Coulomb resistance as a moment [N.m]).

    Moments M_L = M_R = slope + f * resistance with |f| < 1 hold the chair at rest (models.md §2, WSL form).
    """
    p = PURE.ChairParams(**values)
    n_r, n_c = PURE.static_loads(p)
    resistance = p.mu_r * n_r + p.mu_c * n_c
    return 0.5 * p.m * p.g * math.sin(p.slope) * p.r, 0.5 * resistance * p.r


def _segments(draw: st.DrawFn, values: list[float]) -> list[float]:
    """``values`` held over consecutive segments of the run, cut at drawn steps."""
    cuts = sorted(draw(CUT) for _ in values[1:])
    bounds = [0, *cuts, STEPS]
    return [values[i] for i in range(len(values)) for _ in range(bounds[i + 1] - bounds[i])]


SCENARIOS = ("push", "coast", "hold", "reverse", "turn", "segments")
SCENARIO_DRAW = st.sampled_from(SCENARIOS)
CUT = st.integers(1, STEPS - 1)
HOLD_FRACTIONS = st.lists(st.one_of(st.just(0.0), st.floats(-0.7, 0.7)), min_size=1, max_size=5)
LEVEL_KIND = st.sampled_from(("zero", "below breakaway", "any"))
SIGNED_UNIT = st.floats(-1.0, 1.0)
CADENCE, PHASE = st.floats(0.2, 3.0), UNIT
ANGLE = st.floats(-math.pi, math.pi)
CASTER_KIND = st.sampled_from(("trailing", "constant", "smooth", "segments"))
SWEEP, RATE = st.floats(0.0, 4.0), st.floats(0.1, 5.0)
COUNT = st.integers(1, 8)


@st.composite
def moments(draw: st.DrawFn, scenario: str, values: dict[str, Any], t: list[float]) -> tuple[list[float],
                                                                                             list[float]]:
    """(M_L, M_R) of a scenario: pushing, coasting to a stop, held at rest below breakaway, reverse, turning,
    piecewise-constant with large moments."""
    hold, limit = breakaway(values)
    if scenario == "hold":  # zero moments at rest, and moments below the breakaway moment
        held = _segments(draw, [hold + f * limit if f else 0.0 for f in draw(HOLD_FRACTIONS)])
        return held, held
    amplitude = 1.0 + (299.0 if scenario == "segments" else 79.0) * draw(UNIT)  # [N.m]
    if scenario == "segments":

        def level() -> float:
            kind = draw(LEVEL_KIND)
            return (0.0 if kind == "zero" else hold + draw(SIGNED_UNIT) * limit if kind == "below breakaway"
                    else amplitude * draw(SIGNED_UNIT))

        count = draw(COUNT)
        return _segments(draw, [level() for _ in range(count)]), _segments(draw, [level() for _ in range(count)])
    cadence, phase = draw(CADENCE), draw(PHASE)
    share = draw(SIGNED_UNIT)  # left / right asymmetry
    sign = -1.0 if scenario == "reverse" else 1.0
    stop = math.inf
    if scenario == "coast":
        # Pushes of k times the breakaway moment over the first fifth of the run at most, on the level: a chair
        # that started at rest then coasts for at most (k - 1) times as long as it was pushed, so it stops
        # within the run (one that started rolling at v0 may too).
        amplitude, stop = limit * (1.5 + 2.5 * draw(UNIT)), t[-1] * (0.05 + 0.15 * draw(UNIT))
    left, right = [], []
    for tk in t:
        push = amplitude * max(0.0, math.sin(2.0 * math.pi * cadence * tk)) if tk < stop else 0.0
        if scenario == "turn":  # pivot: the wheels pushed against each other
            left.append(-push * share)
            right.append(push * math.sin(2.0 * math.pi * (cadence * tk + phase)))
        elif scenario == "coast":
            left.append(push)
            right.append(push)
        else:
            left.append(sign * push * (1.0 - 0.5 * share))
            right.append(sign * push * (1.0 + 0.5 * share))
    return left, right


@st.composite
def caster_angles(draw: st.DrawFn, t: list[float]) -> tuple[list[float], list[float]]:
    """phi_L, phi_R: trailing, constant anywhere (reversed casters too), smooth sweeps across +-pi/2, or held."""
    kind = draw(CASTER_KIND)
    if kind == "trailing":
        return [0.0] * len(t), [0.0] * len(t)
    if kind == "constant":
        phi_l, phi_r = draw(ANGLE), draw(ANGLE)
        return [phi_l] * len(t), [phi_r] * len(t)
    if kind == "segments":
        count = draw(COUNT)
        return (_segments(draw, [draw(ANGLE) for _ in range(count)]),
                _segments(draw, [draw(ANGLE) for _ in range(count)]))
    centre, sweep, rate = draw(ANGLE), draw(SWEEP), draw(RATE)
    return ([centre + sweep * math.sin(rate * tk) for tk in t],
            [-centre + sweep * math.cos(1.3 * rate * tk) for tk in t])


H_DRAW = st.one_of(_log_uniform(*H_SPAN), st.sampled_from((1e-3, H_SPAN[1])))
SCRUB_DRAW = st.one_of(st.just(0.0), st.floats(1e-3, SPANS["c_s"][1]))


@st.composite
def runs(draw: st.DrawFn) -> tuple[dict[str, Any], float, str, Series]:
    """(parameters, h, scenario, inputs per step)."""
    scenario, h = draw(SCENARIO_DRAW), draw(H_DRAW)
    values = draw(chair_values(h))
    if values["dynamics"] == "WSC":  # a yaw scrub resistance in about half the runs of the model that has one
        values["c_s"] = draw(SCRUB_DRAW)
    if scenario == "coast":  # on the level, with some rolling resistance to stop the chair
        values.update(slope=0.0, mu_r=max(values["mu_r"], 0.005), mu_c=max(values["mu_c"], 0.005))
    t = [k * h for k in range(STEPS)]
    m_l, m_r = draw(moments(scenario, values, t))
    phi_l, phi_r = draw(caster_angles(t))
    return values, h, scenario, list(zip(m_l, m_r, phi_l, phi_r, strict=True))


# --- branch counting on the pure model --------------------------------------------------------------------------

class Branches:
    """Counts the branches of Wheelchair.advance and _newton that the runs reach, by wrapping the functions of the
    pure copy for the test's duration (this changes no number).

    A sub-step calls resistance_forces once, plus once per Newton start and once per line-search trial; Newton
    computes one direction per iteration, so trials - directions are the halvings of the step.
    """

    def __init__(self, module: ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
        self.counts: Counter[str] = Counter()
        self._in_newton = False
        forces, direction = module.resistance_forces, module._newton_direction
        newton = module.Wheelchair._newton

        def counted_forces(v: float, omega: float, res: tuple[tuple[float, float, float], ...],
                           v_eps: float) -> Any:
            if self._in_newton:
                self.counts["trial"] += 1
            else:  # the saturated and smooth cases of each resistance, at the start of the sub-step
                self.counts["substep"] += 1
                for _, a_v, a_w in res:
                    u = (a_v * v + a_w * omega) / v_eps
                    self.counts["u > 19" if u > 19.0 else "u < -19" if u < -19.0 else "smooth"] += 1
            return forces(v, omega, res, v_eps)

        def counted_direction(*args: float) -> Any:
            self.counts["direction"] += 1
            return direction(*args)

        def counted_newton(model: Any, *args: Any) -> Any:
            self.counts["newton"] += 1
            self.counts["trial"] -= 1  # Newton's first evaluation, at the start point, is not a trial
            self._in_newton, before = True, self.counts["direction"]
            try:
                return newton(model, *args)
            finally:
                self._in_newton = False
                if self.counts["direction"] - before == 60:
                    self.counts["newton at 60 iterations"] += 1

        monkeypatch.setattr(module, "resistance_forces", counted_forces)
        monkeypatch.setattr(module, "_newton_direction", counted_direction)
        monkeypatch.setattr(module.Wheelchair, "_newton", counted_newton)

    def report(self) -> dict[str, int]:
        c = self.counts
        return {**c, "fast path": c["substep"] - c["newton"], "halving": c["trial"] - c["direction"]}


def configurations(values: dict[str, Any], h: float) -> Iterator[str]:
    """The branches of coefficients, driving_forces, contact_resistances and advance that a run's parameters take."""
    model = values["dynamics"]
    yield f"model {model}"
    yield "air drag" if values["CdA"] * values["rho"] else "no air drag"
    if model == "WSC":
        yield "casters" if values["mu_c"] * values["x_G"] else "no caster drag"
        yield "yaw scrub" if values["c_s"] else "no yaw scrub"
    yield "sub-steps" if h > values["h_max"] else "one step"


def regimes(values: dict[str, Any], inputs: Series, states: list[Any]) -> Iterator[str]:
    """The physical regimes a run went through, step by step (from the Python states)."""
    v_eps, b = values["v_eps"], values["b"]
    for (m_l, m_r, phi_l, phi_r), before, after in zip(inputs, states, states[1:], strict=False):
        still = abs(before.v) < v_eps and abs(after.v) < v_eps and abs(b * after.omega) < v_eps
        if still and (m_l or m_r):
            yield "held below breakaway"
        elif still:
            yield "at rest, no moment"
        if not (m_l or m_r) and abs(before.v) >= v_eps > abs(after.v):
            yield "coasted to a stop"
        if after.v < -19.0 * v_eps:
            yield "reverse"
        if abs(b * after.omega) > 19.0 * v_eps:
            yield "turning"
        if max(abs(m_l), abs(m_r)) > 100.0:
            yield "large moment"
        if values["dynamics"] == "WSC" and values["mu_c"] > 0.0 and (math.cos(phi_l) < 0.0 or math.cos(phi_r) < 0.0):
            yield "caster leading"


def close(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return all(abs(x - y) <= ATOL + RTOL * abs(y) for x, y in zip(a, b, strict=True))


def test_spans_lie_in_the_declared_ranges() -> None:
    assert set(SPANS) | {"dynamics", "x_G", "slope", "h_max"} == set(FIELDS)
    for name, (lo, hi, _) in SPANS.items():
        assert lo < hi and _in_declared_range(name, lo, hi), name
    assert _in_declared_range("h_max", H_MAX_SPAN[0], H_MAX_SPAN[1])


def test_kernel_equals_the_python_model_on_randomized_runs(layout: Layout, kernel: KernelLibrary,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    branches = Branches(PURE, monkeypatch)
    seen: Counter[str] = Counter()
    worst = [0.0]

    # derandomized: the same 200 runs every time, so the coverage asserted below cannot go missing by chance (a
    # random draw once had no piecewise-constant run above 100 N.m)
    @settings(max_examples=200, deadline=None, derandomize=True)
    @given(runs())
    def check(run: tuple[dict[str, Any], float, str, Series]) -> None:
        values, h, scenario, inputs = run
        seen[f"scenario {scenario}"] += 1
        seen.update(configurations(values, h))
        model = PURE.Wheelchair(PURE.ChairParams(**values))  # as the FMU builds it (ModelSlave._start_model)
        kernel.set_params(kernel_params(layout, values))
        state = model.initial_state()
        native = kernel.initial_state(inputs[0])
        assert native == tuple(state)
        states = [state]
        for k, u in enumerate(inputs):
            try:
                state, out = model.step(state, u, h)
            except InputError:  # far outside the model's range (e.g. the yaw instability of a chair rolling
                # backward fast): the kernel's state is non-finite too, by the model's own test (base._nonfinite)
                with contextlib.suppress(NativeBuildError):
                    native, _ = kernel.step(native, u, h)
                    assert not math.isfinite(sum(native)), f"step {k}: the model refused, the kernel gave {native}"
                seen["refused a non-finite state, both"] += 1
                break
            native, native_out = kernel.step(native, u, h)
            if native != tuple(state) or native_out != tuple(out):
                assert close(native, state) and close(native_out, out), (
                    f"step {k} ({scenario}, {values}, h = {h!r}):\n native {native} {native_out}\n"
                    f" python {tuple(state)} {tuple(out)}")
                worst[0] = max(worst[0], *(abs(x - y) / max(abs(y), 1.0)
                                           for x, y in zip(native + native_out, state + out, strict=True)))
            states.append(state)
        seen.update(regimes(values, inputs, states))

    check()
    reached = {**branches.report(), **seen}
    print(f"native Wheelchair: worst difference (relative, absolute below 1) {worst[0]:.3g}; "
          f"reached {sorted(reached.items())}")
    # Every branch of the step and every regime the task names: reached by design of the strategies (each
    # scenario and model is drawn in about a sixth / third of the runs), checked here so that a change of the
    # strategies that loses one fails. Cruising beyond 19 v_eps takes the fast path; starting, stopping and
    # holding take Newton; the line search halves where a step crosses zero speed from a saturated start (its
    # full Newton step flips the resistance: residual 2F against F), as the coast scenario's stops do when
    # the chair decelerates by more than 19 v_eps in one step.
    for name in ("fast path", "newton", "halving", "u > 19", "u < -19", "smooth", "held below breakaway",
                 "at rest, no moment", "coasted to a stop", "reverse", "turning", "large moment", "caster leading",
                 "model WSC", "model WSL", "model IRE", "air drag", "no air drag", "casters", "no caster drag",
                 "yaw scrub", "no yaw scrub", "sub-steps", "one step"):
        assert reached.get(name, 0) > 0, f"the randomized runs never reached {name!r}: {sorted(reached.items())}"


# --- the physics of tests/test_wheelchair.py through the kernel -------------------------------------------------

COULOMB = {"mu_r": 0.015, "mu_c": 0.015, "CdA": 0.0}  # K5, K6: resistance mu m g = 13.2435 N whatever x_G
H = 1e-3
MODELS = ("WSC", "WSL", "IRE")


def run_kernel(kernel: KernelLibrary, t_end: float, inputs: tuple[float, float, float, float] = (0.0,) * 4,
               state0: tuple[float, ...] | None = None, h: float = H) -> list[tuple[float, ...]]:
    """The states every h up to t_end, from state0 (default: the kernel's initial state)."""
    state = kernel.initial_state(inputs) if state0 is None else state0
    states = [state]
    for _ in range(round(t_end / h)):
        state, _ = kernel.step(state, inputs, h)
        states.append(state)
    return states


def set_params(kernel: KernelLibrary, layout: Layout, **values: Any) -> Callable[[str], float]:
    kernel.set_params(kernel_params(layout, values))
    p = PURE.ChairParams(**values)
    return lambda name: float(getattr(p, name))


@pytest.mark.parametrize("model", MODELS)
def test_k5_coast_down_stops_in_finite_time(layout: Layout, kernel: KernelLibrary, model: str) -> None:
    # K5: m_eq = 92.222 kg, a = 0.1436 m/s², from 1.5 m/s stops after 10.445 s and 7.834 m (models.md §6).
    param = set_params(kernel, layout, dynamics=model, v0=1.5, **COULOMB)
    states = run_kernel(kernel, 12.0)
    assert states[0] == (1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), "the initial state from v0"
    v = [s[0] for s in states]
    assert (v[0] - v[5000]) / 5.0 == pytest.approx(0.1436, abs=5e-5), "deceleration of Coulomb resistance"
    k = next(i for i, speed in enumerate(v) if speed < param("v_eps"))
    assert k * H == pytest.approx(10.445, abs=1.5e-3), "time to stop"
    assert states[k][2] == pytest.approx(7.834, abs=5e-4), "distance to stop"
    assert min(v) >= 0.0, "the chair must not roll back after it stops"
    assert max(v[k + 50:]) < 1e-9 and states[-1][2] - states[k][2] < 1e-6, "no creep after the stop"


@pytest.mark.parametrize("model", MODELS)
def test_k6_push_from_rest(layout: Layout, kernel: KernelLibrary, model: str) -> None:
    # K6: both wheels 10 N·m for 0.5 s from rest, resistance 13.24 N -> v = 0.2896 m/s (WSC = WSL = IRE).
    set_params(kernel, layout, dynamics=model, **COULOMB)
    states = run_kernel(kernel, 0.5, (10.0, 10.0, 0.0, 0.0))
    assert states[-1][0] == pytest.approx(0.2896, abs=5e-5)
    assert all(s[1] == 0.0 for s in states), "symmetric pushing does not turn"


def test_k7_one_wheel_push_wsc_and_ire(layout: Layout, kernel: KernelLibrary) -> None:
    # K7: right wheel only, 10 N·m, no friction, x_G = 0, J_O = 6: WSC v̇ = 0.3614 m/s², ω̇ = 1.5117 rad/s², the
    # left wheel rolls back at −0.0618 m/s²; IRE: left 0, right 0.7229 m/s².
    frictionless = {"mu_r": 0.0, "mu_c": 0.0, "CdA": 0.0, "x_G": 0.0, "J_G": 6.0}
    for model, v_dot, omega_dot, left, right in (("WSC", 0.3614, 1.5117, -0.0618, None),
                                                 ("IRE", None, None, 0.0, 0.7229)):
        param = set_params(kernel, layout, dynamics=model, **frictionless)
        state, out = kernel.step(kernel.initial_state((0.0, 10.0, 0.0, 0.0)), (0.0, 10.0, 0.0, 0.0), H)
        if v_dot is not None:
            assert state[0] / H == pytest.approx(v_dot, abs=5e-5)
            assert state[1] / H == pytest.approx(omega_dot, abs=5e-5)
        assert out[0] * param("r") / H == pytest.approx(left, abs=5e-5), model
        if right is not None:
            assert out[1] * param("r") / H == pytest.approx(right, abs=5e-5)


@pytest.mark.parametrize("model", MODELS)
def test_at_rest_no_creep_and_held_below_breakaway(layout: Layout, kernel: KernelLibrary, model: str) -> None:
    # Coulomb stiction: zero moments leave the chair exactly at rest; moments of 70 % of the breakaway moment
    # (13.2435 N x r on both wheels) move it less than v_eps h per step; 150 % roll it off at the Coulomb rate
    # 0.5 x 13.2435 N / m_eq (m_eq = 92.222 kg, K5): 0.0718 m/s after 1 s.
    param = set_params(kernel, layout, dynamics=model, **COULOMB)
    assert all(s == (0.0,) * 7 for s in run_kernel(kernel, 10.0))
    moment = 0.5 * 0.015 * param("m") * param("g") * param("r")
    held = run_kernel(kernel, 5.0, (0.7 * moment, 0.7 * moment, 0.0, 0.0))
    assert max(abs(s[0]) for s in held) < param("v_eps") and held[-1][2] < param("v_eps") * 5.0
    rolling = run_kernel(kernel, 1.0, (1.5 * moment, 1.5 * moment, 0.0, 0.0))
    assert rolling[-1][0] == pytest.approx(0.5 * 13.2435 / 92.222, abs=5e-4)


@pytest.mark.parametrize(("fine", "bad"), [
    ({"x_s": 0.45}, {"x_G": 0.5}), ({"x_s": 0.45}, {"x_G": 0.41}),
    ({"x_s": 1e-5, "d": 1e-6, "x_G": 0.0}, {"x_G": 1e-5}),
    ({"x_s": 3.0}, {"x_G": 100.0}), ({"x_s": 1e16}, {"x_G": 2.5e16}), ({"x_s": 0.45}, {"d": 0.45}),
    ({"x_s": 0.06, "x_G": 0.0}, {"d": 0.07}),
    ({"dynamics": "WSL"}, {"omega0": 0.1}), ({"dynamics": "WSL"}, {"omega0": -1e-300}),
])
def test_setup_refuses_what_chair_params_check_refuses(layout: Layout, kernel: KernelLibrary, fine: dict[str, Any],
                                                       bad: dict[str, float]) -> None:
    # ChairParams.check: the casters' contacts ahead of O, the centre of mass behind them, WSL without yaw; the same
    # message as the Python model's, naming the parameter, its value and unit.
    with pytest.raises(ParameterError) as python:
        PURE.ChairParams(**{**fine, **bad})
    values = kernel_params(layout, fine)
    names = [v.name for v in layout.params]
    for name, value in bad.items():
        values[names.index(name)] = value
    with pytest.raises(NativeBuildError) as native:
        kernel.set_params(values)
    assert str(native.value) == f"Wheelchair: parameters refused: {python.value}"


def test_kernel_state_turns_non_finite_where_the_model_refuses_it(layout: Layout, kernel: KernelLibrary) -> None:
    # Far outside the model's range: frictionless WSC on a 1 rad slope with the centre of mass over the casters'
    # contacts and a yaw rate at the start; rolling backward, its yaw grows until the step overflows (explicit
    # gyroscopic terms). The model refuses that step (InputError); the kernel gives the same non-finite state, which the
    # FMI wrapper refuses (fmi2Error).
    values = {"dynamics": "WSC", "m": 20.0, "J_G": 0.5, "I_w": 0.0, "x_G": 0.25, "x_s": 0.5, "d": 0.25, "y_s": 0.0,
              "mu_r": 0.0, "mu_c": 0.0, "CdA": 0.0, "slope": 1.0, "omega0": 1.0, "h_max": 0.02}
    model = PURE.Wheelchair(PURE.ChairParams(**values))
    kernel.set_params(kernel_params(layout, values))
    state, native, u = model.initial_state(), kernel.initial_state((0.0,) * 4), (0.0,) * 4
    for k in range(1000):
        try:
            state, _ = model.step(state, u, 0.02)
        except InputError:
            break
        native, _ = kernel.step(native, u, 0.02)
        assert native == tuple(state), f"step {k}"
    else:
        pytest.fail("the model did not overflow: the case no longer shows the refusal")
    with pytest.raises(NativeBuildError, match="non-finite"):
        kernel.step(native, u, 0.02)
    assert k > 500 and max(abs(x) for x in native) > 1e100
