"""A controller of one's own in the master: a pure pursuit for the heading, PI loops for the speeds.

Run it (docs/usage.md, "From Python"): ``python examples/pure_pursuit.py [folder]``. It steps the closed loop on
circle-feasible, prints every second, saves the run and builds its report beside our MPC's, as ``cosim report``.
The gains are this example's own, tuned by hand on circle-feasible: not a design.
"""

import sys
import time

import numpy as np

import sprayer_cosim as sc


class PurePursuitPI(sc.ControllerBase):
    """Steer toward the reference point ``ahead`` steps on (pure pursuit: omega = 2 v sin(eta) / L), close the gap
    along the path with the speed, and hold v and omega by PI loops whose steering has the duty's first claim."""

    name = "pure-pursuit-pi"

    def __init__(self, Ts=0.1, ahead=5, gap_gain=3.0, kp=(2.0, 0.6), ki=(4.0, 1.5)):
        self.Ts, self.ahead, self.gap_gain = Ts, ahead, gap_gain
        self.kp, self.ki, self.integral = np.array(kp), np.array(ki), np.zeros(2)

    def solve(self, meas, ref):
        t0 = time.perf_counter()
        c, s = np.cos(meas["alpha"]), np.sin(meas["alpha"])
        j = min(self.ahead, len(ref.x) - 1)
        dx, dy = ref.x[j] - meas["x"], ref.y[j] - meas["y"]
        lateral, gap = -s * dx + c * dy, c * (ref.x[0] - meas["x"]) + s * (ref.y[0] - meas["y"])  # robot frame
        v_d = float(ref.v[0]) + self.gap_gain * gap
        omega_d = 2.0 * v_d * lateral / max(dx * dx + dy * dy, 1e-6)
        e = np.array([v_d - meas["v"], omega_d - meas["omega"]])
        common, differential = self.kp * e + self.ki * (self.integral + e * self.Ts)
        differential = float(np.clip(differential, -1.0, 1.0))
        room = 1.0 - abs(differential)
        if abs(common) < room:  # integrate only while the duties are not saturated (anti-windup)
            self.integral += e * self.Ts
        common = float(np.clip(common, -room, room))
        u = np.array([common - differential, common + differential])  # u_L, u_R
        return sc.Plan(u, np.tile(u[:, None], (1, len(ref.x) - 1)), "ok", time.perf_counter() - t0)


def main(folder="pure-pursuit-runs"):
    scenario = sc.load("circle-feasible", {"name": "circle-feasible.pure-pursuit"})  # its own results folder
    loop = sc.ClosedLoop(scenario, controller=PurePursuitPI(scenario.mpc.Ts))
    for step in loop:
        if step.k % 10 == 9:
            print(f"t = {step.time:4.1f} s  x = {step.outputs['x']:+.3f} m  y = {step.outputs['y']:+.3f} m")
    ours = loop.result()
    sc.save(ours, folder, force=True)
    sc.save(sc.run("circle-feasible"), folder, force=True)  # the project's MPC, reported beside it
    end = ours.metrics["position"]["end"]
    print(f"{ours.meta['controller']}: {1e3 * end:.3g} mm off at the end -> {sc.report(folder)['html']}")


if __name__ == "__main__":
    main(*sys.argv[1:])
