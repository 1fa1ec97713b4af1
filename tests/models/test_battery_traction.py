"""The battery and the wheels' slip, beyond the paper, in the Python oracle and the C FMU alike (FMI 2.0 and 3.0).

Each against a closed form: the supply's voltage and the charge's fall at a constant current (a steady straight
drive, whose current the battery's resistance lowers), the slip at which each wheel carries a steady load (the
traction curve inverted), rolling without slip as the limit of an ever stiffer traction, and the paper's plant
exactly as it was at the defaults.
"""

import math

import numpy as np
import pytest

from sprayer_cosim.cosim.sim.plant_fmu import OUTPUT_NAMES, FMUPlant
from sprayer_cosim.models.parameters import GRAVITY, ParameterError, Parameters
from sprayer_cosim.models.plant import (
    coefficients,
    initial_state,
    open_circuit_voltage,
    rhs,
    rk4_step_limit,
    simulate,
    slip,
    steady_slip,
    traction,
)

EXTRA = ("SoC", "U_bat", "I_bat", "slip_L", "slip_R")


def run_fmu(p: Parameters, u, seconds: float, fmi: int, h_int: float = 1e-3) -> dict[str, np.ndarray]:
    """The FMU's outputs (ours and the extra ones) every 0.1 s for ``seconds``, from rest, at constant ``u``."""
    with FMUPlant(fmi_version=fmi) as fmu:
        assert fmu.extra_names == EXTRA
        fmu.initialize({**p.as_dict(), "h_int": h_int})
        fmu.set_inputs(list(u))
        rows = []
        for k in range(int(round(seconds / 0.1))):
            fmu.do_step(0.1 * k, 0.1)
            rows.append(np.concatenate([fmu.outputs(), fmu.extras()]))
    rows = np.array(rows)
    return {n: rows[:, k] for k, n in enumerate(OUTPUT_NAMES + EXTRA)}


def test_the_open_circuit_voltage_curve():
    p = Parameters().replace(ocv_drop=0.2)
    assert open_circuit_voltage(p, 1.0) == p.U_0  # full: the paper's source voltage, exactly
    assert open_circuit_voltage(p, 0.5) == pytest.approx(p.U_0 * (1 - 0.1 * (0.5 + 0.5**8)), rel=1e-15)
    assert open_circuit_voltage(p, 1e-12) == pytest.approx(p.U_0 * 0.8, rel=1e-9)  # empty: 20 % down
    assert open_circuit_voltage(p, 0.0) == 0.0  # the pack's protection cuts it off
    soc = np.linspace(0.01, 1, 100)
    assert np.all(np.diff([open_circuit_voltage(p, s) for s in soc]) > 0)  # falls as it discharges
    with pytest.raises(ParameterError, match="SoC0 must be at most 1"):
        Parameters().replace(SoC0=1.2)
    with pytest.raises(ParameterError, match="ocv_drop must be at most 1"):
        Parameters().replace(ocv_drop=1.5)


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_defaults_leave_the_papers_plant_exactly_as_it_was(fmi):
    """An ideal supply (Q_bat = R_bat = 0, full) and rolling without slip (mu = 0): the paper's plant, bit for bit."""
    p = Parameters()
    u = np.array([0.8, 0.6, 2.0, -0.5, 1.0])
    s = initial_state(p) + np.array([1.5, -0.7, 40.0, 55.0, 0, 0, 0.3, 0, 0, 0, 0])
    k = coefficients(p)
    i_sum = s[0] + s[1]
    assert rhs(s, u, p)[0] == (p.U_0 * u[0] - p.R_a * s[0] - p.R_z * i_sum - p.K_b * s[2]) / p.L_a  # eq. 25's input
    assert rhs(s, u, p)[8] == 0.0 and k.S > 0  # the charge never moves
    out = run_fmu(p, u, 1.0, fmi)
    assert np.all(out["U_bat"] == p.U_0) and np.all(out["SoC"] == 1.0)
    assert np.all(out["slip_L"] == 0.0) and np.all(out["slip_R"] == 0.0)
    np.testing.assert_allclose(out["I_bat"], u[0] * out["i_L"] + u[1] * out["i_R"], rtol=1e-14)


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_supply_sags_and_the_charge_falls_as_the_closed_form_says(fmi):
    """A straight drive at duty u: i = u U_oc / (R_a + 2 R_z + 2 K_b^2 / (a_l + a_r) + 2 R_bat u^2) per motor,
    U_bat = U_oc - R_bat 2 u i, and the charge falls at 2 u i / (3600 Q_bat) per second."""
    p = Parameters().replace(Q_bat=20.0, R_bat=0.5, ocv_drop=0.15, SoC0=0.3, m_h0=0.0)  # slow: quasi-steady
    duty = 0.7
    out = run_fmu(p, (duty, duty, 0.0, 0.0, 0.0), 40.0, fmi)
    k = coefficients(p, 0.0)
    for j in (299, 399):  # 30 s and 40 s: settled (the slowest pole's time constant is about 2.5 s)
        u_oc = open_circuit_voltage(p, out["SoC"][j])
        i = duty * u_oc / (p.R_a + 2 * p.R_z + 2 * p.K_b**2 / (k.a_l + k.a_r) + 2 * p.R_bat * duty**2)
        assert out["i_L"][j] == pytest.approx(i, rel=1e-5) and out["i_R"][j] == pytest.approx(i, rel=1e-5)
        assert out["U_bat"][j] == pytest.approx(u_oc - p.R_bat * 2 * duty * i, rel=1e-6)
        assert out["U_bat"][j] < p.U_0 - 1.0  # a real sag: the charge's and the resistance's
    i = out["I_bat"][349] / 2 / duty
    fall = out["SoC"][299] - out["SoC"][399]
    assert fall == pytest.approx(2 * duty * i * 10.0 / (3600 * p.Q_bat), rel=1e-3)  # the current drifts by 0.05 %
    ideal = run_fmu(p.replace(R_bat=0.0, Q_bat=0.0, SoC0=1.0), (duty, duty, 0.0, 0.0, 0.0), 40.0, fmi)
    assert out["v"][-1] < ideal["v"][-1] - 0.05  # the sagging supply drives the robot slower


@pytest.mark.parametrize("fmi", [2, 3])
def test_an_empty_pack_cuts_the_supply(fmi):
    p = Parameters().replace(Q_bat=0.002, SoC0=0.5, m_h0=0.0)  # 3.6 As: empty within seconds at full duty
    out = run_fmu(p, (1.0, 1.0, 0.0, 0.0, 0.0), 8.0, fmi)
    assert out["SoC"][-1] == 0.0 and out["U_bat"][-1] == 0.0
    assert abs(out["v"][-1]) < 0.05 * np.max(out["v"])  # the robot coasts to rest


def test_slip_is_measured_against_the_faster_of_rim_and_ground():
    p = Parameters().replace(mu=0.6)
    assert slip(p, 1.0 / p.r_G, 0.8) == pytest.approx(0.2, rel=1e-12)  # driving: (rim - ground) / rim
    assert slip(p, 0.8 / p.r_G, 1.0) == pytest.approx(-0.2, rel=1e-12)  # braking: / ground
    assert slip(p, 0.0, 0.05) == pytest.approx(-0.5, rel=1e-12)  # below V_SLIP: / V_SLIP, finite at rest
    F_L, F_R = traction(p, 40.0, 1.0 / p.r_G, 1.0 / p.r_G, 1.0, 0.0)
    assert F_L == F_R == 0.0  # no slip, no traction
    normal = 40.0 * GRAVITY
    F_L, _ = traction(p, 40.0, 1.0 / p.r_G, 0.0, 0.8, 0.0)
    assert F_L == pytest.approx(0.6 * normal * p.L_R / p.D * (1 - math.exp(-0.2 / p.s_0)), rel=1e-12)
    assert steady_slip(p, F_L, normal * p.L_R / p.D) == pytest.approx(0.2, rel=1e-9)


def test_the_traction_is_janosi_and_hanamotos_local_form_063_of_the_peak_at_s0():
    """The local form on the whole wheel (docs/design.md), not the patch-integrated one (1/e = 0.37 at s_0)."""
    p = Parameters().replace(mu=0.5)
    rim = 1.0 / (1.0 - p.s_0)  # (rim - ground) / rim = s_0 with the ground at 1 m/s
    F_L, _ = traction(p, 40.0, rim / p.r_G, 1.0 / p.r_G, 1.0, 0.0)
    peak = 0.5 * 40.0 * GRAVITY * p.L_R / p.D
    assert F_L / peak == pytest.approx(1 - math.exp(-1), rel=1e-12)
    assert abs(F_L / peak - math.exp(-1)) > 0.2  # far from the patch-integrated form's share


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_steady_load_slips_each_wheel_as_the_traction_curve_says(fmi):
    """Straight, at constant duty against a 60 N pull: each wheel carries (K_v v + 60) / 2 at the slip that
    the inverted curve gives, and its motor's torque balances it, K_b i = K_r omega + r_G F."""
    p = Parameters().replace(mu=0.5, s_0=0.08, m_h0=0.0)
    out = run_fmu(p, (0.9, 0.9, -60.0, 0.0, 0.0), 40.0, fmi)
    v, w, i = out["v"][-1], out["omega_L"][-1], out["i_L"][-1]
    F = (p.K_v * v + 60.0) / 2
    want = steady_slip(p, F, p.m_b * GRAVITY / 2)
    assert 0.02 < want < 0.5
    assert out["slip_L"][-1] == pytest.approx(want, rel=1e-6) and out["slip_R"][-1] == pytest.approx(want, rel=1e-6)
    assert (p.r_G * w - v) / (p.r_G * w) == pytest.approx(want, rel=1e-6)  # the outputs' own speeds say it too
    assert p.K_b * i == pytest.approx(p.K_r * w + p.r_G * F, rel=1e-6)


@pytest.mark.slow
def test_rolling_is_the_limit_of_an_ever_stiffer_traction():
    from scipy.integrate import solve_ivp

    p = Parameters()
    u = np.array([0.6, 0.8, 5.0, -0.5, 0.0])
    t = np.linspace(0, 3, 31)
    rolling = simulate(p, initial_state(p), (0, 3), u, t_eval=t).y[:7]
    errors = []
    for mu, s_0 in ((0.8, 0.1), (8.0, 0.01), (80.0, 0.001)):  # ever stiffer: a stiff solver (Radau)
        q = p.replace(mu=mu, s_0=s_0)
        res = solve_ivp(lambda _, s, q=q: rhs(s, u, q), (0, 3), initial_state(q), "Radau", t, rtol=1e-10, atol=1e-12)
        errors.append(np.abs(res.y[:7] - rolling)[4:6].max())
    assert errors[0] > 1e-3 and errors[2] < 1e-5  # the pose: mm apart at the softest, um at the stiffest
    assert errors[0] / errors[1] > 5 and errors[1] / errors[2] > 5  # about as the stiffness grows


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_fmu_follows_the_oracle_with_battery_and_slip(fmi):
    p = Parameters().replace(Q_bat=0.05, R_bat=0.2, SoC0=0.95, mu=0.4, s_0=0.1, grade_x=0.05, C_rr=0.03, m_h0=4.0)
    p = p.replace(L_L=0.21, L_R=0.32, K_r=3e-4)  # an asymmetric robot: the wheels' loads and arms differ
    rng = np.random.default_rng(7)
    with FMUPlant(fmi_version=fmi) as fmu:
        fmu.initialize({**p.as_dict(), "alpha0": 0.4, "h_int": 2.5e-4})
        s, t = initial_state(p, alpha0=0.4), 0.0
        for _ in range(8):
            u = np.array(
                [rng.uniform(-1, 1), rng.uniform(-1, 1), rng.normal(0, 5), rng.normal(0, 1), rng.uniform(0, 1)]
            )
            fmu.set_inputs(list(u))
            fmu.do_step(t, 0.25)
            s = simulate(p, s, (t, t + 0.25), u, rtol=1e-11, atol=1e-12).y[:, -1]
            t += 0.25
            got = dict(zip(OUTPUT_NAMES + EXTRA, np.concatenate([fmu.outputs(), fmu.extras()]), strict=True))
            names = ("i_L", "i_R", "omega_L", "omega_R", "x", "y", "alpha", "m_h", "SoC", "v", "omega")
            want = dict(zip(names, s, strict=True))
            for name, value in want.items():
                assert got[name] == pytest.approx(value, rel=1e-5, abs=1e-7), name
            assert got["slip_L"] == pytest.approx(slip(p, s[2], s[9] - p.L_L * s[10]), rel=1e-5, abs=1e-7)
            assert got["I_bat"] == pytest.approx(u[0] * s[0] + u[1] * s[1], rel=1e-5, abs=1e-7)
    assert s[8] < 0.95 - 1e-4  # the charge moved


def test_slip_tightens_the_integration_step_limit():
    rolling = rk4_step_limit(Parameters()).h_max
    slipping = rk4_step_limit(Parameters().replace(mu=0.8)).h_max
    assert slipping < rolling / 3  # the traction's stiffness at rest, (mu N / (s_0 V_SLIP)) against the masses
    assert slipping > 1e-3  # the default h_int still integrates it


def test_the_fmus_step_limit_with_slip_is_the_oracles():
    p = Parameters().replace(mu=0.8)
    limit = rk4_step_limit(p).h_max
    from sprayer_cosim.cosim.sim.plant_fmu import FMUError

    with FMUPlant() as fmu:
        fmu.initialize({**p.as_dict(), "h_int": limit * (1 - 1e-4)})
        with pytest.raises(FMUError, match="above RK4's stability limit"):
            fmu.initialize({**p.as_dict(), "h_int": limit * (1 + 1e-3)})


def test_the_supply_summary_is_its_integral():
    from sprayer_cosim.analysis.metrics import supply_summary

    t = np.linspace(0.0, 2.0, 201)
    u, i = np.full_like(t, 0.5), 2.0 + t  # I_bat = 2 x 0.5 (2 + t) = 2 + t
    U = 24.0 - 0.1 * (2.0 + t)
    out = supply_summary(t, u, u, i, i, U, np.linspace(1.0, 0.9, 201))
    exact = (24.0 * (2 * 2 + 2**2 / 2) - 0.1 * ((2 + 2.0) ** 3 - 2.0**3) / 3) / 3600  # int (24 - 0.1 I) I dt
    assert out["energy_Wh"] == pytest.approx(exact, rel=1e-5)
    assert out["U_bat_min_V"] == pytest.approx(24.0 - 0.4) and out["SoC_end"] == pytest.approx(0.9)
    assert out["max_abs_motor_current_A"] == 4.0 and out["max_supply_current_A"] == pytest.approx(4.0)
    assert supply_summary(t, u, u, i, i)["energy_Wh"] is None  # a plant with no U_bat output


@pytest.mark.slow
def test_a_field_run_reports_its_battery_and_the_report_says_so(tmp_path):
    """examples/wet-slope.toml: wet clay, a 10 % grade, a small battery, the currents bounded."""
    import json
    from pathlib import Path

    from sprayer_cosim.cosim.cli import main

    example = Path(__file__).resolve().parents[2] / "examples" / "wet-slope.toml"
    assert main(["run", str(example), "--out", str(tmp_path)]) == 0
    meta = json.loads((tmp_path / "wet-slope" / "run.json").read_text())
    import pandas as pd

    df = pd.read_parquet(tmp_path / "wet-slope" / "timeseries.parquet")
    assert df["slip_L"].abs().max() > 0.01 and df["SoC"].iloc[-1] < 0.995  # it slipped, and it drained
    power = df["U_bat"] * (df["u_L"] * df["i_L"] + df["u_R"] * df["i_R"])
    from scipy.integrate import trapezoid

    assert meta["supply"]["energy_Wh"] == pytest.approx(trapezoid(power, df["time"]) / 3600, rel=1e-12)
    # the charge fell by what the energy at the mean voltage says, within the sag's spread (Q_bat = 0.5 A h)
    ah = meta["supply"]["energy_Wh"] / df["U_bat"].mean()
    assert 1.0 - df["SoC"].iloc[-1] == pytest.approx(ah / 0.5, rel=0.02)
    assert meta["lost"] is None and meta["solver_failures"] == 0
    assert main(["report", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    assert f"Its battery gave {meta['supply']['energy_Wh']:.3g} Wh" in text
    assert f"its charge {100 * df['SoC'].iloc[-1]:.3g} % at the end" in text
