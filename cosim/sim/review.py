"""``cosim review SCENARIO``: is the controller design sound, before it runs? (cf. MATLAB's ``review``).

Each check gives pass, warn or fail and one line of explanation:

- the QP Hessian is positive definite (and how well conditioned);
- the unconstrained closed loop is stable at representative reference
  points (the spectral radius of A + B K, K the MPC's unconstrained gain);
- the prediction model is controllable there, and the estimator's model is
  observable from the measured outputs (with its disturbance states);
- the bounds are feasible at the start (the first QP);
- the reference asks for speeds and duties within the bounds;
- the FMU's integration step ``sim.h_int`` is inside RK4's stability limit
  for the plant's fastest pole (validation refuses a step beyond it; a step
  above half the limit is a warning: its error grows fast near the limit);
- the start pose against the reference's first point: the MPC is linearised
  along the reference, so a start far off it, or facing away, is a warning;
- the closed loop from that start: the scenario is run once on the plant FMU
  (with its inputs and noise), and a run that fails, stops, or loses its
  robot (:func:`cosim.sim.runner.lost_robot`, ``sim.lost_m``), fails.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from sprayer_cosim.cosim.config.settings import Scenario
from sprayer_cosim.cosim.control.brake import holding_current
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.models.error_model import augmented
from sprayer_cosim.models.plant import rk4_step_limit, steady_state
from sprayer_cosim.models.trajectories import reference, wrap_scalar

PASS, WARN, FAIL = "pass", "warn", "fail"
#: A start this far from the reference's first point [m], or turned this far from its heading [rad], is a
#: warning: the MPC's error model is linearised along the reference (assumed thresholds).
START_FAR_M, START_TURNED_RAD = 1.0, np.pi / 2


@dataclasses.dataclass(frozen=True)
class Check:
    name: str
    status: str
    detail: str

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _start_measurement(sc: Scenario) -> dict[str, float]:
    """The FMU's outputs at t = 0: at rest at the start pose, the tank full."""
    x0, y0, a0 = sc.start
    z = dict(i_L=0.0, i_R=0.0, omega_L=0.0, omega_R=0.0, v=0.0, omega=0.0)
    return {**z, "x": x0, "y": y0, "alpha": a0, "m_h": sc.parameters.m_h0}


def _sample_times(sc: Scenario, n: int = 5) -> np.ndarray:
    return np.linspace(0.0, sc.duration, n)


def unconstrained_gain(ctl: LTVMPC, ref_point) -> np.ndarray:
    """K with u~(0) = K z0 for the unconstrained QP at a frozen reference point (condensed form)."""
    c = ctl.config
    frozen = type(ref_point)(
        *(np.full(c.P + 1, float(getattr(ref_point, f))) for f in ("x", "y", "alpha", "v", "omega"))
    )
    cols = []
    base = None
    for j in range(-1, ctl.n_z):
        z0 = np.zeros(ctl.n_z)
        if j >= 0:
            z0[j] = 1.0
        stages, _ = ctl.stages(frozen, z0=z0)
        R, q = ctl.condense(stages, frozen)
        u = -0.5 * np.linalg.solve(R.T @ R, q)[:2]
        if j < 0:
            base = u
        else:
            cols.append(u - base)
    return np.column_stack(cols)


def review(sc: Scenario) -> list[Check]:
    """Every check of the design of scenario ``sc``."""
    ctl = LTVMPC(sc.mpc, sc.model, sc.mode)
    c = sc.mpc
    checks: list[Check] = [integration_step(sc)]
    t = np.arange(sc.n_steps + 1) * c.Ts
    ref = reference(sc.reference, t)
    if sc.path.follow:  # the reference the MPC gets: the path at its governed progress (s <= t)
        from sprayer_cosim.cosim.control.governor import ProgressGovernor

        ref = ProgressGovernor(sc.reference, sc.path, c, sc.model, s_max=sc.duration).at(t)

    # 1. the reference against the bounds
    v_peak, w_peak = float(np.max(np.abs(ref.v))), float(np.max(np.abs(ref.omega)))
    over = []
    if v_peak > c.v_max:
        over.append(f"|v_ref| reaches {v_peak:.2f} m/s > v_max = {c.v_max:g}")
    if w_peak > c.omega_max:
        over.append(f"|omega_ref| reaches {w_peak:.2f} rad/s > omega_max = {c.omega_max:g}")
    _, u_ref = ctl.steady_states(ref.v, ref.omega)
    u_peak = float(np.max(np.abs(u_ref)))
    if u_peak > c.u_max:
        over.append(f"holding it needs a duty of {u_peak:.2f} > u_max = {c.u_max:g}")
    if over:
        hint = "" if sc.path.follow else "; follow it as a path instead ([path] follow = true) to keep its shape"
        checks.append(
            Check("reference within the bounds", FAIL, "; ".join(over) + ": the robot cannot follow it in time" + hint)
        )
    else:
        checks.append(
            Check(
                "reference within the bounds",
                PASS,
                ("followed as a path: the governed reference's " if sc.path.follow else "")
                + f"peak |v_ref| {v_peak:.2f} <= {c.v_max:g} m/s, |omega_ref| {w_peak:.2f} <= {c.omega_max:g} rad/s, "
                f"steady duty {u_peak:.2f} <= {c.u_max:g}",
            )
        )

    # 2. the first QP: Hessian and feasibility at the start
    meas = _start_measurement(sc)
    plan = ctl.solve(meas, reference(sc.reference, np.arange(c.P + 1) * c.Ts))
    R = ctl.condenser.R
    eig = np.linalg.eigvalsh(R.T @ R)
    cond = float(eig.max() / eig.min()) if eig.min() > 0 else np.inf
    if eig.min() <= 0:
        checks.append(Check("QP Hessian positive definite", FAIL, f"smallest eigenvalue {eig.min():.3g} <= 0"))
    else:
        status = WARN if cond > 1e10 else PASS
        checks.append(
            Check(
                "QP Hessian positive definite",
                status,
                f"eigenvalues {eig.min():.3g} .. {eig.max():.3g} (condition {cond:.3g}); the slacks add "
                f"{2 * c.slack_weight:g} I",
            )
        )
    if not plan.ok:
        checks.append(Check("bounds feasible at the start", FAIL, f"the first QP failed: {plan.status}"))
    elif plan.slack_max > 1e-6:
        checks.append(
            Check(
                "bounds feasible at the start",
                WARN,
                f"the first QP needs the soft speed bounds relaxed by {plan.slack_max:.3g}",
            )
        )
    else:
        checks.append(
            Check("bounds feasible at the start", PASS, f"the first QP is {plan.status}, with no slack needed")
        )

    # 3. closed loop and controllability at representative reference points
    radii, ranks = [], []
    for tk in _sample_times(sc):
        rp = reference(sc.reference, float(tk))
        v, a = float(rp.v), float(rp.alpha)
        if sc.mode == "tracking":
            A, B, _ = augmented(ctl.dyn, v, a)
        else:
            A, B = ctl.dyn.Ad, ctl.dyn.Bd
        K = unconstrained_gain(ctl, rp)
        radii.append(float(np.max(np.abs(np.linalg.eigvals(A + B @ K)))))
        ranks.append(int(np.linalg.matrix_rank(np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(len(A))]))))
    worst = max(radii)
    where = ", ".join(f"{r:.3f}" for r in radii)
    if worst < 1 - 1e-6:
        checks.append(Check("unconstrained closed loop stable", PASS, f"spectral radii {where} at t = {_times(sc)} s"))
    elif worst <= 1 + 1e-6:
        checks.append(
            Check(
                "unconstrained closed loop stable", WARN, f"spectral radius reaches 1 ({where}): a mode is not steered"
            )
        )
    else:
        checks.append(Check("unconstrained closed loop stable", FAIL, f"spectral radius {worst:.3f} > 1 ({where})"))
    n = ctl.n_z
    if min(ranks) == n:
        checks.append(Check("prediction model controllable", PASS, f"rank {n} of {n} at every sampled point"))
    else:
        checks.append(
            Check(
                "prediction model controllable",
                WARN,
                f"rank {min(ranks)} of {n} somewhere (ranks {ranks}); at v_r = 0 the lateral error cannot be steered",
            )
        )

    # 4. observability from the measured outputs
    checks.append(_observability(sc))
    # 5. the start, and the closed loop from it
    checks.append(start_check(sc))
    checks.append(closed_loop_check(sc))
    return checks


def _start_error(sc: Scenario) -> tuple[float, float]:
    """The start pose's distance [m] and heading difference [rad] to the reference at t = 0."""
    rp = reference(sc.reference, 0.0)
    x0, y0, a0 = sc.start
    return float(np.hypot(x0 - float(rp.x), y0 - float(rp.y))), abs(wrap_scalar(a0 - float(rp.alpha)))


def start_check(sc: Scenario) -> Check:
    """The start pose against the reference's first point (tracking mode; velocity mode tracks no pose)."""
    name = "start near the reference"
    if sc.mode == "velocity":
        return Check(name, PASS, "velocity mode: the reference is v and omega, no pose to start on")
    d0, da = _start_error(sc)
    text = f"the start is {d0:.3g} m from the reference's first point, its heading {da:.2f} rad off"
    beyond = [f"{START_FAR_M:g} m"] if d0 > START_FAR_M else []
    beyond += [f"{START_TURNED_RAD:.2f} rad"] if da > START_TURNED_RAD else []
    if beyond:
        return Check(
            name,
            WARN,
            text + f" (beyond {' and '.join(beyond)}): the MPC is linearised along the reference, so it may not "
            "bring the robot onto it; see the closed-loop check",
        )
    return Check(name, PASS, text)


def closed_loop_check(sc: Scenario) -> Check:
    """Run the scenario once on the plant FMU: does the robot come onto its reference, or is it lost?"""
    from sprayer_cosim.cosim.errors import CosimError
    from sprayer_cosim.cosim.sim.runner import simulate

    name = "closed loop from the start"
    try:
        result = simulate(sc)
    except CosimError as exc:
        return Check(name, FAIL, f"the run fails: {str(exc).strip().splitlines()[0]}")
    stop = result.meta.get("safe_stop_time_s")
    if stop is not None:
        return Check(name, FAIL, f"the controller stops the robot (a safe stop) at t = {stop:g} s")
    pos = result.metrics["position"]
    if sc.mode == "velocity":
        e_v = result.metrics["e_v"]
        return Check(name, PASS, f"ran {sc.duration:g} s: |e_v| {abs(e_v['steady_state_error']):.3g} m/s at the end")
    d0, _ = _start_error(sc)
    text = (
        f"ran {sc.duration:g} s: from {d0:.3g} m off at the start to {pos['tail_mean']:.3g} m on average over "
        f"the last {pos['tail_s']:g} s ({pos['end']:.3g} m at the end)"
    )
    bound = sc.sim.lost_m
    if result.meta["lost"]:
        return Check(
            name,
            FAIL,
            text + f": the robot does not come onto its reference (more than sim.lost_m = {bound:g} m off at the "
            "end, and not half as far as at the start)",
        )
    if bound and pos["tail_mean"] > bound:
        return Check(name, WARN, text + f": still more than sim.lost_m = {bound:g} m off at the end")
    tolerance = sc.sim.track_tolerance
    if tolerance and pos["tail_mean"] > tolerance:
        return Check(name, WARN, text + f": beyond what the task allows, sim.track_tolerance = {tolerance:g} m")
    return Check(name, PASS, text + (f", within sim.track_tolerance = {tolerance:g} m" if tolerance else ""))


def integration_step(sc: Scenario) -> Check:
    """``sim.h_int`` against RK4's stability limit on the plant's poles (see :func:`models.plant.rk4_step_limit`)."""
    limit = rk4_step_limit(sc.parameters)
    text = (
        f"h_int = {1e3 * sc.sim.h_int:.3g} ms; RK4 is stable up to {1e3 * limit.h_max:.3g} ms "
        f"(fastest pole {limit.pole.real:.0f} 1/s)"
    )
    if sc.sim.h_int > limit.h_max:
        return Check("integration step stable", FAIL, text + ": the run would diverge")
    if sc.sim.h_int > 0.5 * limit.h_max:
        return Check("integration step stable", WARN, text + ": within a factor 2 of the limit, inaccurate")
    return Check("integration step stable", PASS, text)


def _times(sc: Scenario) -> str:
    return ", ".join(f"{x:g}" for x in _sample_times(sc))


def _observability(sc: Scenario) -> Check:
    if sc.estimator.type == "none":
        return Check(
            "observable from the measured outputs", PASS, "full-state feedback (the paper): nothing to estimate"
        )
    from sprayer_cosim.cosim.sim.runner import make_estimator

    est = make_estimator(sc)
    est._relinearise(sc.model.m_h0)
    ranks = []
    for tk in _sample_times(sc):
        rp = reference(sc.reference, float(tk))
        s = est.reference_state(float(rp.x), float(rp.y), float(rp.alpha), float(rp.v), float(rp.omega))
        _, u = steady_state(sc.model, float(rp.v), float(rp.omega))
        F = est.jacobian(s, u)
        H = est._H
        obs = np.vstack([H @ np.linalg.matrix_power(F, k) for k in range(est.n)])
        ranks.append(int(np.linalg.matrix_rank(obs, tol=1e-9 * np.abs(obs).max())))
    names = ", ".join(est.filtered)
    if min(ranks) == est.n:
        return Check(
            "observable from the measured outputs",
            PASS,
            f"rank {est.n} of {est.n} ({', '.join(est.names)}) from {names}",
        )
    return Check(
        "observable from the measured outputs",
        FAIL,
        f"rank {min(ranks)} of {est.n} from {names}: some of {', '.join(est.names)} cannot be estimated",
    )


def format_checks(checks: list[Check]) -> str:
    width = max(len(c.name) for c in checks)
    return "\n".join(f"{c.status.upper():<4}  {c.name:<{width}}  {c.detail}" for c in checks)


def to_json(checks: list[Check]) -> str:
    return json.dumps([c.as_dict() for c in checks], indent=2)


def plausibility_warnings(sc: Scenario) -> list[str]:
    """What runs but is likely a mistake, one line each: a stall current beyond ``sim.plausible_current``, a grade
    that a safe stop cannot hold within its current (:func:`cosim.control.brake.holding_current`), and an
    estimator that cannot observe its state from the outputs it measures (``cosim review`` fails the same)."""
    p = sc.parameters
    stall = p.U_0 / (p.R_a + p.R_z)
    out = []
    if stall > sc.sim.plausible_current:
        out.append(
            f"a motor's stall current U_0 / (R_a + R_z) = {stall:.3g} A is beyond sim.plausible_current = "
            f"{sc.sim.plausible_current:g} A (no motor driver of a field robot passes it: are parameters.U_0, R_a "
            f"and R_z as meant?)"
        )
    hold = holding_current(p)
    if sc.mpc.safe_stop_after > 0 and hold > sc.mpc.safe_stop_current:
        out.append(
            f"a safe stop cannot hold on this grade: at rest on its steepest heading a motor needs {hold:.3g} A "
            f"(m g s / sqrt(1 + s^2), the tank full), beyond mpc.safe_stop_current = {sc.mpc.safe_stop_current:g} A; "
            f"it would roll"
        )
    observable = _observability(sc)
    if observable.status == FAIL:
        out.append(f"the estimator is not observable from measurement.outputs: {observable.detail}")
    return out
