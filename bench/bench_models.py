"""Benchmark of the physics core: 60 s of WSC + caster estimator at a 1 ms step, against solve_ivp.

Run: ``make bench`` (or ``.venv/bin/python bench/bench_models.py``). Prints medians over repeats, measured side
by side in this one run, and the accuracy of both against a tight reference integration of the same equations.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import time
import timeit
from pathlib import Path
from types import ModuleType

import numpy as np
from scipy.integrate import solve_ivp

import wcfmi.models.caster
import wcfmi.models.wheelchair
from builds import build_of, pure_module, pure_package
from wcfmi.models.caster import CasterEstimator, CasterParams, caster_rate
from wcfmi.models.wheelchair import ChairInputs, ChairParams, Wheelchair, derivatives

T_END, H, REPEATS = 60.0, 1e-3, 5
P = ChairParams()


def hand_moments(t: float) -> tuple[float, float]:
    """Smooth pushes at 1 Hz (sin² pulses, 40 % duty), steering left for a while: [N.m]."""
    phase = t % 1.0
    pulse = 9.0 * math.sin(math.pi * phase / 0.4) ** 2 if phase < 0.4 else 0.0
    steer = 0.4 * math.sin(2 * math.pi * t / 20.0)
    return pulse * (1 - steer), pulse * (1 + steer)


def pure_models(folder: Path) -> tuple[ModuleType, ModuleType]:
    """The wheelchair and caster modules from their sources as plain Python, as an FMU carries them."""
    package = pure_package(folder)
    return pure_module(package, "wheelchair"), pure_module(package, "caster")


def stepped(chair_module: ModuleType = wcfmi.models.wheelchair,
            caster_module: ModuleType = wcfmi.models.caster) -> tuple[float, np.ndarray]:
    chair = chair_module.Wheelchair(chair_module.ChairParams())
    est = caster_module.CasterEstimator(caster_module.CasterParams.matching(chair.params))
    n = round(T_END / H)
    moments = [hand_moments(k * H) for k in range(n)]
    cs, es = chair.initial_state(v=1.0), est.initial_state()
    phi_l = phi_r = 0.0
    started = time.perf_counter()
    for k in range(n):
        m_l, m_r = moments[k]
        cs, co = chair.step(cs, (m_l, m_r, phi_l, phi_r), H)
        es, _eo = est.step(es, (co[0], co[1], 0.0, 0.0), H)
        phi_l, phi_r = es[0], es[1]
    wall = time.perf_counter() - started
    return wall, np.array([cs.v, cs.omega, es.phi_L, es.phi_R, cs.x, cs.y])


def monolithic_rhs(c, held: bool):  # the same equations as one ODE: (v, ω, φ_L, φ_R, x, y, ψ)
    samples = [hand_moments(k * H) for k in range(round(T_END / H) + 1)]

    def rhs(t, z):
        v, omega, phi_l, phi_r, _, _, psi = z
        m_l, m_r = samples[min(int(t / H), len(samples) - 1)] if held else hand_moments(t)
        v_dot, omega_dot = derivatives(c, v, omega, ChairInputs(m_l, m_r, phi_l, phi_r))
        return [v_dot, omega_dot, caster_rate(phi_l, v, omega, P.x_s, P.y_s, P.d),
                caster_rate(phi_r, v, omega, P.x_s, -P.y_s, P.d), v * math.cos(psi), v * math.sin(psi), omega]
    return rhs


def integrate(rtol: float, atol: float, method: str, held: bool = False) -> tuple[float, np.ndarray, int]:
    """solve_ivp over the whole run: on the continuous pushes, or on the 1 kHz samples held (max_step = h)."""
    rhs = monolithic_rhs(Wheelchair(P).coefficients, held)
    started = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, T_END), [1.0, 0, 0, 0, 0, 0, 0], rtol=rtol, atol=atol, method=method,
                    max_step=H if held else 0.05)
    wall = time.perf_counter() - started
    v, omega, phi_l, phi_r, x, y, _ = sol.y[:, -1]
    return wall, np.array([v, omega, phi_l, phi_r, x, y]), sol.nfev


def error(z: np.ndarray, ref: np.ndarray) -> str:
    return (f"|dv| {abs(z[0] - ref[0]):.1e} m/s, |dphi| {math.degrees(max(abs(z[2] - ref[2]), abs(z[3] - ref[3]))):.1e}"
            f" deg, |dpos| {math.hypot(z[4] - ref[4], z[5] - ref[5]):.1e} m")


def per_step_costs() -> list[tuple[str, float]]:
    """Median cost [µs] of one 1 ms step of each model, moving, through the step contract."""
    from wcfmi.models.biofeedback import Biofeedback, BiofeedbackInputs
    from wcfmi.models.compensator import Compensator, CompensatorInputs
    from wcfmi.models.hand import HandImpedance
    from wcfmi.models.motor import MotorInputs, MotorPlant
    from wcfmi.models.propulsion.synthetic import SyntheticUser, UserInputs

    chair, est = Wheelchair(P), CasterEstimator(CasterParams.matching(P))
    user = SyntheticUser(hand=HandImpedance())
    cases = [
        ("Wheelchair (WSC)", chair, chair.initial_state(v=1.2, omega=0.3), ChairInputs(12.0, 14.0, 0.1, 0.05)),
        ("CasterEstimator", est, est.initial_state(phi_L=0.1), (4.0, 4.4, 0.0, 0.0)),
        ("MotorPlant", MotorPlant(), MotorPlant().initial_state(), MotorInputs(4.0, 4.4, 0.5, 0.5, 12.0, 14.0)),
        ("Compensator", Compensator(), Compensator().initial_state(), CompensatorInputs(4.0, 4.4, 12.0, 14.0)),
        ("Biofeedback", Biofeedback(), Biofeedback().initial_state(),
         BiofeedbackInputs(8.0, 8.0, 20.0, 20.0, -30.0, -30.0, 10.0, 10.0, 1.0, 1.0, 3.0, 3.0, 1.0, 1.0)),
        ("SyntheticUser (hand impedance)", user, user.initial_state(), UserInputs(1.0, 1.0, 3.0, 3.0, 0.0)),
    ]
    costs = []
    for name, model, state, inputs in cases:
        step = model.step
        # from t = 0.4 s: the user mid-push (the others do not read t)
        runs = timeit.repeat(lambda step=step, state=state, inputs=inputs: step(state, inputs, H, 0.4),
                             number=2000, repeat=15)
        costs.append((name, statistics.median(runs) / 2000 * 1e6))
    return costs


def main() -> None:
    print(f"cost of one 1 ms step through the step contract, {build_of(wcfmi.models.wheelchair)} "
          "(median of 15 x 2000 calls)")
    for name, cost in per_step_costs():
        print(f"  {name:32s} {cost:6.2f} us")
    print(f"60 s of WSC + caster estimator, h = {H * 1e3:g} ms, medians of {REPEATS} runs")
    with tempfile.TemporaryDirectory() as tmp:
        pure = pure_models(Path(tmp))
        ours, slow = [], []
        for _ in range(REPEATS):  # interleaved, so that a load on the machine weighs on both alike
            ours.append(stepped())
            slow.append(stepped(*pure))
    wall, wall_pure = statistics.median(w for w, _ in ours), statistics.median(w for w, _ in slow)
    z_ours = ours[0][1]
    assert np.array_equal(z_ours, slow[0][1]), "compiled and pure models disagree"
    plain = [integrate(1e-3, 1e-6, "RK45") for _ in range(REPEATS)]
    wall_plain = statistics.median(w for w, _, _ in plain)
    held = [integrate(1e-3, 1e-6, "RK45", held=True) for _ in range(max(1, REPEATS // 2))]
    wall_held = statistics.median(w for w, _, _ in held)
    _, ref, nfev = integrate(1e-10, 1e-12, "DOP853")
    print(f"  reference: solve_ivp DOP853 rtol 1e-10 ({nfev} evaluations); final v = {ref[0]:.4f} m/s, "
          f"path end ({ref[4]:.2f}, {ref[5]:.2f}) m")
    per_step = wall / (T_END / H) * 1e6
    print(f"  wcfmi step contract, 1 ms co-simulation steps, {build_of(wcfmi.models.wheelchair)}: {wall:7.3f} s ="
          f" {T_END / wall:6.1f}x real time, {per_step:5.2f} us/step; {error(z_ours, ref)}")
    print(f"  the same sources as pure Python (as inside the FMUs): {wall_pure:7.3f} s = {T_END / wall_pure:6.1f}x"
          f" real time, {wall_pure / (T_END / H) * 1e6:5.2f} us/step; the same numbers, bit for bit;"
          f" compiled / pure speed-up {wall_pure / wall:.2f}")
    print(f"  solve_ivp RK45, the same 1 kHz samples held (max_step = h): {wall_held:7.3f} s ="
          f" {T_END / wall_held:6.1f}x real time; {error(held[0][1], ref)}")
    print(f"  solve_ivp RK45, adaptive on the continuous pushes (not a co-simulation): {wall_plain:7.3f} s ="
          f" {T_END / wall_plain:6.1f}x real time; {error(plain[0][1], ref)}")
    print(f"  time ratio solve_ivp / wcfmi: held samples {wall_held / wall:.1f}, continuous {wall_plain / wall:.2f}")
    print("  (the reference and the adaptive run see the continuous pushes; wcfmi sees them held for 1 ms and couples"
          " the estimator one step late, as a co-simulation does: its error is that of the hold)")


if __name__ == "__main__":
    main()
