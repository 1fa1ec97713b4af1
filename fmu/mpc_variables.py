"""The variable table of SprayerMPC.fmu, the LTV MPC as a co-simulation FMU (docs/fmu.md).

Inputs are the plant outputs the MPC reads, under SprayerRobot.fmu's names,
so that an engine connects them name to name. Outputs are the duties and
the solve's diagnostics. Parameters are the scenario's ``[mpc]`` values, the
reference (as the Harmonic trajectory every reference type is) and the
plant parameters of the prediction model, under the plant's names.

The defaults are ``MPCConfig()``'s but for the terminal weight (none), that is
the built-in ``circle-feasible`` scenario's, with its reference (x = cos t,
y = sin t); a test holds them to
the Python code (this module is standard library only: the FMU is built
before numpy is installed). Value references: inputs 1-10, outputs 20-25,
plant parameters from 100 in the plant's order, MPC settings from 200, the
reference from 300.
"""

from __future__ import annotations

from sprayer_cosim.fmu.variables import BY_NAME as PLANT_BY_NAME
from sprayer_cosim.fmu.variables import Variable
from sprayer_cosim.models.parameters import SPECS

MODEL_IDENTIFIER = "SprayerMPC"

#: the plant outputs the MPC reads, in the C controller's order (fmu/c/mpc/mpc.h: mpc_step's y)
MEASURED = ("i_L", "i_R", "omega_L", "omega_R", "x", "y", "alpha", "v", "omega", "m_h")
#: plant parameters the prediction model uses (models/plant.py's linear_matrices, steady_state)
MODEL_PARAMETERS = tuple(s.name for s in SPECS if s.name not in ("rho", "A_pipe", "v_flow"))
#: cosine terms per reference axis (fmu/c/mpc/mpc.h: MPC_TERMS)
TERMS = 4

INPUTS = tuple(
    Variable(
        name,
        1 + k,
        "input",
        PLANT_BY_NAME[name].unit,
        0.0,
        f"measured {PLANT_BY_NAME[name].description} (the plant output {name})",
        display_unit=PLANT_BY_NAME[name].display_unit,
    )
    for k, name in enumerate(MEASURED)
)

OUTPUTS = (
    Variable("u_L", 20, "output", "1", 0.0, "left motor duty to apply, in [-1, 1]"),
    Variable("u_R", 21, "output", "1", 0.0, "right motor duty to apply, in [-1, 1]"),
    Variable(
        "status",
        22,
        "output",
        "1",
        0.0,
        "the solve: 0 solved; 1 no convergence and 2 numerical failure (the previous plan shifted applied); "
        "3 safe stop (duties 0; this solve was the last failure); 4 a non-finite measurement; "
        "5 stopped earlier (duties 0, no solve)",
    ),
    Variable("iterations", 23, "output", "1", 0.0, "the solve's iterations: the active set's, or the interior point's"),
    Variable(
        "slack_max", 24, "output", "1", 0.0, "largest slack of the soft speed bounds (-1 when the QP was not solved)"
    ),
    Variable(
        "solve_time",
        25,
        "output",
        "s",
        0.0,
        "wall time of the solve behind the duties (diagnostic, not reproducible; 0 under delay compensation, whose "
        "solve ran in the step before)",
    ),
)

_MODEL = tuple(
    Variable(
        name,
        100 + k,
        "parameter",
        PLANT_BY_NAME[name].unit,
        PLANT_BY_NAME[name].start,
        f"prediction model: {PLANT_BY_NAME[name].description}",
        rule=PLANT_BY_NAME[name].rule,
        min=PLANT_BY_NAME[name].min,
        max=PLANT_BY_NAME[name].max,
    )
    for k, name in enumerate(MODEL_PARAMETERS)
)

_SETTINGS = (
    Variable("mode", 200, "parameter", "1", 0.0, "0: tracking (the 9-state error model); 1: velocity (4-state)"),
    Variable("mpc_P", 201, "parameter", "1", 10.0, "prediction horizon P [steps] (structural: fixed at generation)"),
    Variable("mpc_m", 202, "parameter", "1", 5.0, "control horizon m [steps] (structural: fixed at generation)"),
    Variable("mpc_Ts", 203, "parameter", "s", 0.1, "sample time Ts; each doStep must be one Ts", rule="positive"),
    Variable("mpc_W_x", 204, "parameter", "1", 10.0, "weight of e_x (tracking) or e_v (velocity); ASSUMED"),
    Variable("mpc_W_y", 205, "parameter", "1", 10.0, "weight of e_y (tracking) or e_omega (velocity); ASSUMED"),
    Variable("mpc_W_alpha", 206, "parameter", "1", 10.0, "weight of e_alpha (tracking); ASSUMED"),
    Variable("mpc_L_u_L", 207, "parameter", "1", 0.1, "weight of the left duty move; ASSUMED", rule="positive"),
    Variable("mpc_L_u_R", 208, "parameter", "1", 0.1, "weight of the right duty move; ASSUMED", rule="positive"),
    Variable("mpc_v_max", 209, "parameter", "m/s", 1.2, "soft bound on |v| (structural)", rule="positive"),
    Variable("mpc_omega_max", 210, "parameter", "rad/s", 1.2, "soft bound on |omega| (structural)", rule="positive"),
    Variable("mpc_u_max", 211, "parameter", "1", 1.0, "hard bound on |duty| (structural)", rule="positive"),
    Variable("mpc_slack_weight", 212, "parameter", "1", 1e4, "weight of the slacks (structural)", rule="positive"),
    Variable(
        "mpc_terminal",
        214,
        "parameter",
        "1",
        0.0,
        "1: the LQR cost-to-go as terminal weight (needs W_x = W_y); 0: none",
    ),
    Variable(
        "mpc_du_weight_L",
        215,
        "parameter",
        "1",
        0.0,
        "weight of the left duty's increment per step",
        rule="nonnegative",
    ),
    Variable(
        "mpc_du_weight_R",
        216,
        "parameter",
        "1",
        0.0,
        "weight of the right duty's increment per step",
        rule="nonnegative",
    ),
    Variable(
        "mpc_du_max",
        217,
        "parameter",
        "1",
        0.0,
        "bound on |duty increment| per step, 0: none (structural)",
        rule="nonnegative",
    ),
    Variable("mpc_du_soft", 218, "parameter", "1", 0.0, "1: that bound with a slack (structural)"),
    Variable(
        "mpc_i_max",
        219,
        "parameter",
        "A",
        0.0,
        "soft bound on each motor's |current| over the horizon, 0: none (structural)",
        rule="nonnegative",
    ),
    Variable(
        "mpc_delay_compensation",
        220,
        "parameter",
        "1",
        0.0,
        "1: plan a step ahead (from the state predicted at t + Ts with the duty applied now; the duties of t are "
        "then the plan made at t - Ts, whatever the engine's exchange order); 0: the duties of t from the inputs at t",
    ),
    Variable(
        "exchange_order",
        221,
        "parameter",
        "1",
        0.0,
        "the engine's order: 0 Jacobi (every FMU steps from the same point; a read after a step gives the next "
        "point's duties from the inputs in force); 1 Gauss-Seidel with the controller first (a read after a step "
        "gives the duties that step committed, until the inputs are set again)",
        min=0.0,
        max=1.0,
    ),
    Variable(
        "mpc_safe_stop_after",
        213,
        "parameter",
        "1",
        5.0,
        "failed solves in a row after which the duties are 0 to the end (0: never); ASSUMED",
        rule="nonnegative",
    ),
)


def _axis(name: str, vr: int, offset: float, terms: tuple[tuple[float, float, float], ...]) -> tuple[Variable, ...]:
    out = [
        Variable(f"ref_{name}_offset", vr, "parameter", "m", offset, f"reference {name}(t): offset"),
        Variable(f"ref_{name}_rate", vr + 1, "parameter", "m/s", 0.0, f"reference {name}(t): constant rate"),
        Variable(
            f"ref_{name}_terms", vr + 2, "parameter", "1", float(len(terms)), f"reference {name}(t): cosine terms used"
        ),
    ]
    for k in range(TERMS):
        amp, freq, phase = terms[k] if k < len(terms) else (0.0, 0.0, 0.0)
        out += [
            Variable(f"ref_{name}_amp{k + 1}", vr + 3 + 3 * k, "parameter", "m", amp, f"{name}: amplitude {k + 1}"),
            Variable(
                f"ref_{name}_freq{k + 1}", vr + 4 + 3 * k, "parameter", "rad/s", freq, f"{name}: frequency {k + 1}"
            ),
            Variable(f"ref_{name}_phase{k + 1}", vr + 5 + 3 * k, "parameter", "rad", phase, f"{name}: phase {k + 1}"),
        ]
    return tuple(out)


#: x(t) = offset + rate t + sum_k amp_k cos(freq_k t + phase_k); the default is circle-feasible's (cos t, sin t)
REFERENCE = _axis("x", 300, 0.0, ((1.0, 1.0, 0.0),)) + _axis("y", 320, 0.0, ((1.0, 1.0, -1.5707963267948966),))

PARAMETERS = _MODEL + _SETTINGS + REFERENCE
VARIABLES: tuple[Variable, ...] = INPUTS + OUTPUTS + PARAMETERS
BY_NAME: dict[str, Variable] = {v.name: v for v in VARIABLES}

#: the controller's memory between steps, saved with the FMU state (fmu/c/mpc/mpc.h: MPCMemory)
STATES = (
    *("last_u_L", "last_u_R", "has_plan", "failures", "stopped", "m_lin"),
    *("next_u_L", "next_u_R", "has_next", "next_status", "next_iterations", "next_slack"),  # delay compensation
)  # then the plan, 2 P values

DESCRIPTION = (
    "The LTV MPC of Mekonen, Salau et al. 2024 (eq. 27) for SprayerRobot.fmu, in C: each step samples the "
    "plant outputs, solves the condensed QP and sets the duties. Weights are ASSUMED; see the descriptions."
)
