"""What the MPC's Clarabel settings (``cosim.control.qp.SETTINGS``) cost in accuracy and buy in time, per
built-in scenario.

    python benchmarks/qp_settings.py [--rounds 3]

Each scenario runs in closed loop with Clarabel's defaults and with our
settings, interleaved over the rounds; prints the largest difference of the
applied duties between the two (round 1), and the median Clarabel iterations
and controller time per step of each.

Then the solver's floor: circle-feasible's QPs, recorded from a closed loop,
solved by Clarabel alone (its ``solve`` call, no Python around it) and, if
it is installed (``pip install daqp``), by DAQP, a dual active-set solver
for small dense QPs, on the same data: the time each takes and how far
their solutions are apart.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from sprayer_cosim.cosim.config.catalog import builtin_scenarios
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control import mpc, qp
from sprayer_cosim.cosim.sim.runner import simulate

OURS = dict(qp.SETTINGS)


def _run(name: str, settings: dict) -> tuple[np.ndarray, float, float]:
    qp.SETTINGS.clear()
    qp.SETTINGS.update(settings)
    mpc._structure_cache().clear()  # compiled anew, with these settings
    sc = load_scenario(name)
    ctl = mpc.LTVMPC(sc.mpc, sc.parameters, sc.mode)
    iterations = []
    solve = ctl._solve_qp

    def counted():
        status = solve()
        iterations.append(ctl._compiled.iterations)
        return status

    ctl._solve_qp = counted
    r = simulate(sc, controller=ctl)
    return r.timeseries[["u_L", "u_R"]].to_numpy(), float(np.median(iterations)), r.meta["solve_time_median_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    print(f"our settings: {OURS}")
    head = f"{'scenario':<18} {'max |du|':>9} {'iterations default/ours':>24} {'step default/ours [ms]':>23}"
    print(f"{head} {'ratio':>6}")
    for name in builtin_scenarios():
        times: dict[str, list[float]] = {"default": [], "ours": []}
        duties, its = {}, {}
        for _ in range(args.rounds):
            for label, settings in (("default", {}), ("ours", OURS)):
                u, it, step = _run(name, settings)
                duties.setdefault(label, u)
                its[label] = it
                times[label].append(step)
        d, o = (statistics.median(times[k]) for k in ("default", "ours"))
        du = float(np.abs(duties["default"] - duties["ours"]).max())
        print(
            f"{name:<18} {du:>9.1e} {its['default']:>11.0f} / {its['ours']:<10.0f} "
            f"{1e3 * d:>10.3f} / {1e3 * o:<10.3f} {d / o:>6.2f}"
        )
    qp.SETTINGS.clear()
    qp.SETTINGS.update(OURS)
    floor()


def floor() -> None:
    """Clarabel's own solve time on recorded QPs, and DAQP's on the same ones."""
    import clarabel
    import scipy.sparse as sp

    mpc._structure_cache().clear()
    recorded = []
    raw = qp.CompiledQP._raw

    def recording(self, values):
        q, A_data, b = raw(self, values)
        A = sp.csc_array((A_data.copy(), self._A_indices, self._A_indptr), shape=self._A_shape)
        recorded.append((self._P, q.copy(), A, b.copy(), self._cones))
        return q, A_data, b

    qp.CompiledQP._raw = recording
    try:
        simulate(load_scenario("circle-feasible"))
    finally:
        qp.CompiledQP._raw = raw
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for key, value in OURS.items():
        setattr(settings, key, value)
    P, q, A, b, cones = recorded[0]
    solver = clarabel.DefaultSolver(P, q, A, b, cones, settings)
    times, sols, its = [], [], []
    for _, q, A, b, _ in recorded[1:]:
        solver.update(q=q, A=A.data, b=b)
        t0 = time.perf_counter()
        sol = solver.solve()
        times.append(time.perf_counter() - t0)
        sols.append(np.asarray(sol.x))
        its.append(sol.iterations)
    n, m = A.shape[1], A.shape[0]
    print(
        f"circle-feasible's QP ({n} variables, {m} rows): Clarabel's solve alone, median "
        f"{1e6 * np.median(times):.0f} us over {np.median(its):.0f} iterations "
        f"({1e6 * np.median(times) / np.median(its):.0f} us an iteration)"
    )
    try:
        import daqp
    except ImportError:
        print("DAQP: not installed (pip install daqp)")
        return
    from ctypes import c_int

    times, gaps = [], []
    for (P, q, A, b, _), x in zip(recorded[1:], sols, strict=True):
        H = P.toarray()
        H = H + np.triu(H, 1).T  # Clarabel takes the upper triangle
        Ad = A.toarray()
        t0 = time.perf_counter()
        xd, _, flag, _ = daqp.solve(H, q, Ad, b, np.full(m, -1e30), np.zeros(m, dtype=c_int))
        times.append(time.perf_counter() - t0)
        gaps.append(float(np.abs(xd - x).max()) if flag == 1 else np.inf)
    print(
        f"DAQP on the same QPs (dense, from Python): median {1e6 * np.median(times):.0f} us, "
        f"largest difference from Clarabel's solution {max(gaps):.1e}"
    )


if __name__ == "__main__":
    main()
