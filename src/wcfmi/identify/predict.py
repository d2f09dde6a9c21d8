"""The model's wheel speeds from the measured hand moments: what output error fits (models.md §2, thesis 4.4.3).

:func:`predict_wheel_speeds` is pure and module-level, so it pickles: sweeps (sensitivity of the prediction
error, identification over many trials) call it in worker processes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wcfmi.identify.trial import Trial, as_measured
from wcfmi.models.caster import CasterEstimator, CasterParams
from wcfmi.models.wheelchair import ChairInputs, ChairParams, Wheelchair, body_velocity

Array = NDArray[np.float64]


def predict_wheel_speeds(params: ChairParams, trial: Trial) -> tuple[Array, Array]:
    """(ω_L, ω_R) [rad/s] of the chair ``params`` driven by the trial's hand moments, at the trial's times.

    The chair starts at the trial's initial speeds (:meth:`Trial.initial_speeds`); the moments are held over
    each sample. WSC's caster angles come from the caster estimator (C1) fed by the predicted wheel speeds, from
    the trial's ``phi_L0``, ``phi_R0``, as in the ergometer; WSL and IRE have no casters. ``params.dynamics``
    chooses the model.
    """
    v0, w0 = body_velocity(*trial.initial_speeds(), params.r, params.b)
    chair = Wheelchair(params.replace(v0=float(v0), omega0=0.0 if params.dynamics == "WSL" else float(w0)))
    t = trial.time
    if params.dynamics != "WSC":
        result = chair.simulate(t, M_L=trial.M_L, M_R=trial.M_R)
        return np.asarray(result["omega_L"], dtype=float), np.asarray(result["omega_R"], dtype=float)
    estimator = CasterEstimator(CasterParams.matching(params, phi_L0=trial.phi_L0, phi_R0=trial.phi_R0))
    state, caster = chair.initial_state(), estimator.initial_state()
    omega_l, omega_r = np.empty(len(t)), np.empty(len(t))
    out = chair.outputs(state)
    omega_l[0], omega_r[0] = out.omega_L, out.omega_R
    m_l, m_r = trial.M_L.tolist(), trial.M_R.tolist()
    steps = np.diff(t).tolist()
    for k, h in enumerate(steps):
        state, out = chair.step(state, ChairInputs(m_l[k], m_r[k], caster.phi_L, caster.phi_R), h)
        caster, _ = estimator.step(caster, (out.omega_L, out.omega_R, 0.0, 0.0), h)
        omega_l[k + 1], omega_r[k + 1] = out.omega_L, out.omega_R
    return omega_l, omega_r


def speed_error(params: ChairParams, trial: Trial) -> Array:
    """Predicted minus measured ground speed r ω [m/s] of the measured wheels, one row per wheel.

    The prediction goes through the trial's speed measurement first (:func:`~wcfmi.identify.trial.as_measured`).
    """
    omega_l, omega_r = predict_wheel_speeds(params, trial)
    predicted = np.array([as_measured(omega_l if side == "L" else omega_r, trial) for side in trial.measured])
    return params.r * (predicted - trial.measured_speeds())
