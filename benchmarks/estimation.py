"""What estimation and offset-free tracking cost and buy, measured on the FMU.

    python benchmarks/estimation.py

1. Offset-free: v = 0.8 m/s, omega = 0 against a constant F_d = -30 N (about a
   4 degree slope for 40 kg), encoders with 0.05 rad/s noise: the steady speed
   error over the last 3 s with the disturbance states, without them, and with
   the paper's full-state MPC.
2. circle-feasible with pose (1 cm, 0.01 rad) and encoders (0.2 rad/s): the
   position error over the last 4 s (mean, 95 %) for the KF along the
   reference and the EKF, over 5 seeds; and the cost per control step.
3. The EKF's Jacobian: the analytic one against the finite differences that
   it replaced (18 model calls), median over 2000 calls at one state.
"""

from __future__ import annotations

import time

import numpy as np

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant
from sprayer_cosim.cosim.sim.runner import make_estimator, simulate

NOISY = {
    "measurement.noise.x": 0.01,
    "measurement.noise.y": 0.01,
    "measurement.noise.alpha": 0.01,
    "measurement.noise.omega_L": 0.2,
    "measurement.noise.omega_R": 0.2,
}


def main() -> None:
    with FMUPlant() as plant:
        print("offset-free: v_ref = 0.8 m/s under F_d = -30 N, steady speed error over the last 3 s")
        for label, over in (
            ("EKF with disturbance states", {"estimator.type": "ekf", "estimator.disturbance": True}),
            ("EKF without them", {"estimator.type": "ekf", "estimator.disturbance": False}),
            ("full state (the paper)", {}),
        ):
            base = {"reference.v": 0.8, "reference.omega": 0.0, "inputs.F_d.value": -30.0, "duration": 15.0}
            base |= {"measurement.noise.omega_L": 0.05, "measurement.noise.omega_R": 0.05, "seed": 1}
            df = simulate(load_scenario("velocity-step", {**base, **over}), plant=plant).timeseries
            tail = df["time"] >= 12.0
            err = float(np.mean(df["v_ref"][tail] - df["v"][tail]) / 0.8)
            print(f"  {label:<30} {100 * err:7.3f} %")
        print("circle-feasible, noisy pose + encoders: position error over the last 4 s, 5 seeds")
        for kind in ("ekf", "kf"):
            means, p95s, steps, est = [], [], [], []
            for seed in range(5):
                sc = load_scenario("circle-feasible", {**NOISY, "estimator.type": kind, "seed": seed})
                r = simulate(sc, plant=plant)
                df = r.timeseries
                pos = np.hypot(df["e_x"], df["e_y"]).to_numpy()[df["time"].to_numpy() >= 6.0]
                means.append(pos.mean())
                p95s.append(np.percentile(pos, 95))
                steps.append(r.meta["solve_time_median_s"])
                est.append(r.meta["estimator_time_median_s"])
            print(
                f"  {kind}: mean {1e3 * min(means):.1f}-{1e3 * max(means):.1f} mm, "
                f"95 % {1e3 * min(p95s):.1f}-{1e3 * max(p95s):.1f} mm; "
                f"per step median: MPC {1e3 * np.median(steps):.2f} ms, estimator {1e3 * np.median(est):.2f} ms"
            )

    est = make_estimator(load_scenario("circle-feasible", {"estimator.type": "ekf"}))
    est._relinearise(est.m_h)
    s, u = np.array([1.0, 1.2, 30.0, 35.0, 0.1, 0.2, 1.0, -3.0, 0.5]), np.array([0.3, 0.4])
    cost = {}
    for label, jac in (("analytic", est.jacobian), ("finite differences", est.jacobian_fd)):
        times = []
        for _ in range(2000):
            t0 = time.perf_counter()
            jac(s, u)
            times.append(time.perf_counter() - t0)
        cost[label] = float(np.median(times))
    print(
        f"EKF Jacobian per call: analytic {1e6 * cost['analytic']:.1f} us, finite differences "
        f"{1e6 * cost['finite differences']:.1f} us ({cost['finite differences'] / cost['analytic']:.0f}x)"
    )


if __name__ == "__main__":
    main()
