"""Where and why our figures differ from the paper's: sentences computed from the model's facts and the runs."""

from __future__ import annotations

import numpy as np
import pandas as pd


def gaps(facts: dict, runs: dict[str, pd.DataFrame]) -> list[str]:
    """The gap sentences: rise times, speed bounds, the feasible circle, the integral indices."""
    out = []
    if facts:
        out.append(
            f"**Rise times.** The paper reports a 10-90 % rise time of 0.0723 s for v. From rest at full voltage "
            f"(both duties 1), Table 1's motors with our assumed chassis take "
            f"{facts['full_voltage_rise_time_s']:.2f} s to go from 0.1 to 0.9 m/s and need "
            f"{facts['full_voltage_time_to_1mps_s']:.2f} s to reach 1 m/s: the rotor inertia "
            f"J_m = 0.0025 kg m^2 seen through the gear ratio 25 dominates "
            f"(mechanical poles {facts['mechanical_poles']}). No controller bounded by |duty| <= 1 can rise faster, "
            f"so the paper's sub-0.1 s rise times are not reachable with its own motor data."
        )
        out.append(
            f"**Speed bounds.** The paper's circle x = cos 2t, y = sin 2t asks for v = {facts['circle_v_demand']:.2f} "
            f"m/s and omega = {facts['circle_omega_demand']:.2f} rad/s, "
            f"beyond its own bounds |v|, |omega| <= {facts['bound']:g}; "
            f"the figure-eight peaks at {facts['eight_v_peak']:.2f} m/s. The robot's full-voltage straight speed "
            f"is {facts['top_speed_mps']:.2f} m/s. Our MPC holds the bounds, so on these references it falls behind "
            f"and the pose errors (Table 3) are orders of magnitude above the paper's."
        )
    if "circle-feasible" in runs:
        df = runs["circle-feasible"]
        pos = np.hypot(df["e_x"], df["e_y"])
        out.append(
            f"**A feasible circle.** On x = cos t, y = sin t (1 m/s, inside the bounds), starting 1 m off, the same "
            f"controller converges: position error {pos[df['time'] >= 6].max():.3f} m max from t = 6 s, "
            f"{pos.iloc[-1]:.4f} m at the end."
        )
    out.append(
        "**Integral indices.** The paper's indices for velocity tracking are of order 0.005; with a start at rest "
        "and a 1 m/s step, the IAE of e_v cannot be below about the area under the fastest possible response, "
        "which the rise time above puts near 1 m. Our larger values follow from the physics, not from tuning."
    )
    return out
