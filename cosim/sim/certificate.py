"""A worst-case certificate of the C controller's solver: over a sampled region of states and references, the
interior-point iterations of each solve, against the cap at which the controller stops iterating.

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


def iteration_cap() -> int:
    """The solver's cap, read from its source (``IPM_MAX_ITER``)."""
    found = re.search(r"#define IPM_MAX_ITER (\d+)", (C_DIR / "mpc" / "ipm.c").read_text())
    assert found, "ipm.c defines IPM_MAX_ITER"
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
    iterations, statuses, instructions = [], [], []
    try:
        for meas in sample_region(sc, n, seed):
            ctl.k = meas["k"]
            plan = ctl.solve(meas)
            iterations.append(ctl.iterations[-1])
            statuses.append(plan.status)
        instructions = list(ctl.instructions)
    finally:
        ctl.close()
    its = np.array(iterations)
    cap = iteration_cap()
    return {
        "scenario": sc.name,
        "samples": n,
        "target": target,
        "cap": cap,
        "iterations_max": int(its.max()),
        "iterations_p99": float(np.percentile(its, 99)),
        "iterations_median": float(np.median(its)),
        "at_cap": int((its >= cap).sum()),
        "solved": int(sum(s == "optimal" for s in statuses)),
        "instructions_max": float(max(instructions)) if instructions else None,
    }
