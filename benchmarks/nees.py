"""Monte Carlo NEES of the EKF (20 seeds, 6 s on circle-feasible) in three configurations (docs/estimation.md).

Usage: python benchmarks/nees.py

The filter as tests/cosim/control/test_estimation.py checks it (its noise model the truth), then the default estimator
with the same random chassis force and torque, then the default estimator with none. Each line: the share of instants
after the first second at which the run-average NEES of the 7 physical states is inside its 95 % chi-square
band, its mean (7 expected) and the band.
"""

import numpy as np
from estimation import NOISY  # benchmarks/estimation.py (this folder): the pose and encoder noise
from scipy.stats import chi2

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant
from sprayer_cosim.cosim.sim.runner import simulate

M, n = 20, 7
for label, extra in (
    (
        "test's (no disturbance states)",
        {"estimator.disturbance": False, "estimator.q_force": 2.0, "estimator.q_torque": 0.3, "estimator.q_pose": 1e-6},
    ),
    ("default estimator (disturbance states)", {}),
    ("default estimator, no input noise", {"inputs.F_d.std": 0.0, "inputs.T_d.std": 0.0}),
):
    runs = []
    with FMUPlant() as plant:
        for seed in range(M):
            over = {
                **NOISY,
                "estimator.type": "ekf",
                "seed": seed,
                "start.x": 1.0,
                "duration": 6.0,
                "inputs.F_d.type": "noise",
                "inputs.F_d.std": 2.0,
                "inputs.T_d.type": "noise",
                "inputs.T_d.std": 0.3,
                **extra,
            }
            runs.append(
                simulate(load_scenario("circle-feasible", over), plant=plant).timeseries["est_nees"].dropna().to_numpy()
            )
    avg = np.mean(runs, axis=0)[10:]
    lo, hi = chi2.ppf(0.025, n * M) / M, chi2.ppf(0.975, n * M) / M
    print(
        label,
        "inside band:",
        round(float(np.mean((avg >= lo) & (avg <= hi))), 3),
        "mean NEES",
        round(float(avg.mean()), 2),
        "band",
        round(lo, 2),
        round(hi, 2),
    )
