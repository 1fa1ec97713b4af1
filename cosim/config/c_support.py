"""What the C controller (SprayerMPC.fmu) runs, decided here once; every site that offers it asks this module.

- :func:`c_unsupported`: what its QP and its step lack, from the MPC's settings and the mode alone (the code
  generator, ``cosim build-fmu --controller``, the C controller's own refusal in Python);
- :func:`c_controller_refusal`: a whole scenario under ``controller = "ltv-mpc-c"`` in our master (its
  validation);
- :func:`closed_loop_ssp_refusal`: a whole scenario exported as the closed-loop SSP, which carries the C
  controller and what SSP 1.0 can hold (``cosim export-ssp``).

The C side checks the same rule at initialisation (``fmu/c/mpc/mpc.c``'s ``mpc_check``); a test holds the two
in step (tests/cosim/sim/test_mpc_c.py).
"""

from __future__ import annotations

from sprayer_cosim.cosim.config.tables import MPCConfig


def c_unsupported(config: MPCConfig, mode: str = "tracking") -> str | None:
    """Why the C MPC cannot run ``config`` in ``mode`` (None if it can): what it leaves to Python."""
    W = config.W
    if config.terminal == "lqr" and mode == "tracking" and W[0] != W[1]:
        return (
            "mpc.terminal = 'lqr' with W_x != W_y in tracking mode (its Riccati equation turns with the heading: "
            "not in C yet); make W_x = W_y or set mpc.terminal = 'none'"
        )
    if config.solver != "clarabel":
        solver = config.solver
        own = "the C controller has its own QP solver, a dual active set with an interior point behind it"
        return f"mpc.solver = {solver!r} ({own}); leave it 'clarabel'"
    if config.corridor > 0:
        return "mpc.corridor (not in C yet); leave it 0"
    if config.velocity_model != "lagged":
        return f"mpc.velocity_model = {config.velocity_model!r} (C has eq. 21's 'lagged' model only)"
    return None


def c_controller_refusal(sc) -> str | None:
    """Why scenario ``sc`` cannot run under ``controller = "ltv-mpc-c"`` in our master (None if it can)."""
    why = c_unsupported(sc.mpc, sc.mode)
    if why is None and sc.path.follow:
        why = "path following (path.follow); use controller = 'ltv-mpc'"
    if why is None and sc.estimator.type != "none" and sc.estimator.disturbance:
        why = "disturbance estimates; set estimator.disturbance = false or use controller = 'ltv-mpc'"
    return why


def closed_loop_ssp_refusal(sc) -> str | None:
    """Why scenario ``sc`` has no closed-loop SSP (None when it has): its controller is the one in C, and SSP 1.0
    carries no estimator, measurement noise or delay."""
    if sc.controller == "kanayama-pi":
        return "the closed-loop SSP carries the MPC (SprayerMPC.fmu), not the kanayama-pi baseline"
    why = c_unsupported(sc.mpc, sc.mode)
    if why is None and sc.path.follow:
        why = "path following (path.follow)"
    if why is None and sc.estimator.type != "none":
        why = "an estimator (SprayerMPC.fmu reads the plant's outputs)"
    if why is None and (sc.measurement.noise or sc.measurement.delay):
        why = "measurement noise or delay (SSP 1.0 carries neither)"
    return None if why is None else f"the closed-loop SSP's controller, SprayerMPC.fmu, does not support {why}"
