"""Per-push metrics on a real SmartWheel propulsion trial (models.md §4; data: tests/data/smartwheel)."""

from pathlib import Path

import numpy as np

from wcfmi.models.propulsion import PushParams, push_metrics
from wcfmi.recordings import read_smartwheel_csv

DATA = Path(__file__).parent / "data" / "smartwheel"


def test_push_metrics_on_the_real_trial():
    rec = read_smartwheel_csv(DATA / "pushrimkinetics_propulsion.csv")
    fx, fy, fz = rec.forces.T
    mz = rec.moments[:, 2]
    omega = rec.velocity()
    on_force = push_metrics(rec.time, mz, Fx=fx, Fy=fy, Fz=fz, theta=rec.angle, omega=omega)
    on_moment = push_metrics(rec.time, mz, theta=rec.angle, omega=omega, params=PushParams(signal="moment"))
    s = on_force.summary()
    print(f"\nreal trial ({rec.time[-1]:.1f} s): {len(on_force)} pushes, push time {s['push_time'].mean:.3f} "
          f"± {s['push_time'].sd:.3f} s, push angle {np.degrees(s['push_angle'].mean):.0f} deg, peak Mz "
          f"{s['Mz_peak'].mean:.1f} N.m, mean power {s['P_mean'].mean:.1f} W, cycle {s['cycle_time'].mean:.2f} s")
    # Two independent detections (on F_tot, and on |Mz|/r_h) find the same pushes, to one at the ends.
    assert abs(len(on_force) - len(on_moment)) <= 1 and len(on_force) >= 10
    # Physical coherence: work per push = mean power × push time; pushes propel (positive power and moment).
    assert np.allclose(on_force["work"], on_force["P_mean"] * on_force["push_time"], rtol=1e-9)
    assert s["P_mean"].mean > 0 and s["Mz_peak"].mean > 0
    # The cycle is push + recovery.
    cycle = on_force["cycle_time"][:-1]
    assert np.allclose(cycle, (on_force["push_time"] + on_force["recovery_time"])[:-1], atol=1e-9)
