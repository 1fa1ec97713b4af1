"""A worst-case certificate of the C controller's solver: over a sampled region of states and references, the
iterations of each solve, against the caps at which the controller stops iterating.

The solver is the dual active set (``fmu/c/mpc/qpas.c``, at most ``AS_MAX_ITER`` steps); where it does not
answer (its cap, infeasible rows) the interior-point method (``fmu/c/mpc/ipm.c``) solves the same QP: a
solve's iterations are the active set's, or the interior point's where it handed over (``handed_over``).

The region, around the scenario's reference at a random instant of its run: the pose off it by up to
``pose`` m and ``heading`` rad, the body speeds anywhere in [-0.2, 1.4] m/s and [-1.5, 1.5] rad/s (beyond the
soft bounds of 1.2), the currents in [-5, 5] A, the tank anywhere from empty to full, and the controller's
memory (its last duties and plan) that of the sample before. At the cap (``IPM_MAX_ITER``, 60 in
``fmu/c/mpc/ipm.c``) the solve counts as failed: the controller applies its previous plan shifted (status 1),
held within ``mpc.du_max``, and brakes to rest after ``mpc.safe_stop_after`` failures in a row.
"""

from __future__ import annotations

import re

import numpy as np

from sprayer_cosim.cosim.config.settings import Scenario
from sprayer_cosim.fmu.spec import C_DIR
from sprayer_cosim.models.plant import velocity_output_matrix
from sprayer_cosim.models.trajectories import reference


def iteration_cap(name: str = "IPM_MAX_ITER", source: str = "ipm.c") -> int:
    """A solver's cap, read from its source: the interior point's (``IPM_MAX_ITER``), or the active set's
    (``iteration_cap("AS_MAX_ITER", "qpas.c")``)."""
    found = re.search(rf"#define {name} (\d+)", (C_DIR / "mpc" / source).read_text())
    assert found, f"{source} defines {name}"
    return int(found.group(1))


def sample_region(sc: Scenario, n: int, seed: int = 0, pose: float = 0.5, heading: float = 0.8) -> list[dict]:
    """``n`` measurements (the ten outputs the controller reads, and ``k``, the step they are taken at) over the
    region around ``sc``'s reference."""
    rng = np.random.default_rng(seed)
    p = sc.parameters
    wheels = np.linalg.pinv(velocity_output_matrix(p)[:, 2:])  # (v, omega) -> the shaft speeds
    steps = rng.integers(0, sc.n_steps, n)
    ref = reference(sc.reference, steps * sc.mpc.Ts)
    out = []
    for j in range(n):
        v, w = rng.uniform(-0.2, 1.4), rng.uniform(-1.5, 1.5)
        w_L, w_R = wheels @ np.array([v, w])
        i_L, i_R = rng.uniform(-5.0, 5.0, 2)
        out.append(
            {
                "k": int(steps[j]),
                "x": float(ref.x[j]) + rng.uniform(-pose, pose),
                "y": float(ref.y[j]) + rng.uniform(-pose, pose),
                "alpha": float(ref.alpha[j]) + rng.uniform(-heading, heading),
                "v": v,
                "omega": w,
                "omega_L": float(w_L),
                "omega_R": float(w_R),
                "i_L": float(i_L),
                "i_R": float(i_R),
                "m_h": rng.uniform(0.0, p.m_h0),
            }
        )
    return out


def certify(sc: Scenario, n: int, seed: int = 0, target: str = "host") -> dict:
    """The iterations of the C controller's solves over ``n`` samples of the region, on ``target`` (the PIL
    program: ``host`` runs it natively, ``cortex-m7`` counts the instructions too)."""
    from sprayer_cosim.cosim.sim.pil import PILController

    ctl = PILController(sc.mpc, sc.model, sc.mode, sc.reference, target)
    iterations, statuses, instructions, handed = [], [], [], []
    try:
        for meas in sample_region(sc, n, seed):
            ctl.k = meas["k"]
            before = ctl.handovers
            plan = ctl.solve(meas)
            iterations.append(ctl.iterations[-1])
            statuses.append(plan.status)
            handed.append(ctl.handovers > before)
        instructions = list(ctl.instructions)
    finally:
        ctl.close()
    its, handed = np.array(iterations), np.array(handed, dtype=bool)
    cap = iteration_cap()
    active = its[~handed]
    return {
        "scenario": sc.name,
        "samples": n,
        "target": target,
        "cap": cap,
        "iterations_max": int(its.max()),
        "iterations_p99": float(np.percentile(its, 99)),
        "iterations_median": float(np.median(its)),
        "at_cap": int((its[handed] >= cap).sum()),
        "active_set_cap": iteration_cap("AS_MAX_ITER", "qpas.c"),
        "active_set_iterations_max": int(active.max()) if active.size else None,
        "handed_over": int(handed.sum()),
        "solved": int(sum(s == "optimal" for s in statuses)),
        "instructions_max": float(max(instructions)) if instructions else None,
    }
