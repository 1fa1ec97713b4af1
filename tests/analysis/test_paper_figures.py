"""analysis/paper_figures.py: each "what differs from the paper's figure" line against runs with closed forms.

The runs are made up (first-order responses, exponential errors), so each number a line quotes is known here
from arithmetic, and each branch (a reference beyond or inside the bounds, a rise never reached, a disturbance
that raises or lowers the indices) is taken on purpose.
"""

import math

import numpy as np
import pandas as pd
import pytest

from sprayer_cosim.analysis.paper_figures import PAPER_FIGURES, available, differs
from sprayer_cosim.analysis.tables import paper_values

PV = paper_values()
T = np.linspace(0.0, 10.0, 10001)


def velocity_run(tau_v=0.5, tau_w=0.25, gain=1.0) -> pd.DataFrame:
    v, w = gain * (1 - np.exp(-T / tau_v)), gain * (1 - np.exp(-T / tau_w))
    return pd.DataFrame({"time": T, "v": v, "omega": w, "e_v": v - 1, "e_omega": w - 1})


def tracking_run(v_ref=2.0, omega_ref=2.0, scale=1.0) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "time": T,
            "e_x": 0.3 * scale * (np.exp(-T) + 1),  # decays to an offset, so that the end is not 0
            "e_y": -0.4 * scale * (np.exp(-T) + 1),
            "e_alpha": 0.2 * scale * np.exp(-2 * T),
            "v_ref": np.full_like(T, v_ref),
            "omega_ref": np.full_like(T, -omega_ref),
        }
    )


def paper(table, scenario, signal, metric):
    rows = PV[(PV.table == table) & (PV.scenario == scenario) & (PV.signal == signal) & (PV.metric == metric)]
    return float(rows.value.iloc[0])


def test_fig_8_quotes_both_rise_times_the_papers_and_ours():
    line = differs(8, {"velocity-step": velocity_run()}, PV)
    assert line.startswith("The paper's v rises (10-90 %) in 0.0723 s and omega in 0.071 s; ours take ")
    assert f"ours take {0.5 * math.log(9):.2f} s and {0.25 * math.log(9):.2f} s, because" in line
    rolling = velocity_run()
    rolling["v"] = 0.2 + 0.8 * rolling["v"]  # from 0.2 m/s: past 10 % of the step from rest at once
    line = differs(8, {"velocity-step": rolling}, PV)
    assert f"ours take {0.5 * math.log(8):.2f} s and" in line  # to 0.9 from t = 0, not ln 9 from its first value
    never = differs(8, {"velocity-step": velocity_run(gain=0.5)}, PV)
    assert "ours take never (not within the run) and never (not within the run)," in never


def test_fig_9_quotes_the_largest_errors_after_one_second():
    line = differs(9, {"velocity-step": velocity_run()}, PV)
    assert f"after t = 1 s reach {math.exp(-1 / 0.5):.2f} m/s and {math.exp(-1 / 0.25):.2f} rad/s at most" in line
    assert line.startswith("The paper quotes maximum errors of 0.1 (v) and 0.162 (omega).")
    spiked = velocity_run()
    spiked.loc[spiked.time == 1.0, "e_v"] = -0.5  # from t = 1 s on: the sample at 1 s counts
    assert "after t = 1 s reach 0.50 m/s" in differs(9, {"velocity-step": spiked}, PV)
    missing = PV[PV.table != "timedomain"]
    assert differs(8, {"velocity-step": velocity_run()}, missing).startswith(
        "The paper's v rises (10-90 %) in nan s and omega in nan s"
    )


@pytest.mark.parametrize("number", [10, 11, 12])
def test_figs_10_to_12_say_whether_the_reference_is_beyond_the_bound(number):
    runs = {"circle": tracking_run(), "eight": tracking_run(scale=2.0)}
    line = differs(number, runs, PV)
    beyond = ("the reference demands 2.00 m/s and 2.00 rad/s, beyond the paper's own bound 1.2, and our MPC holds "
              "the bound, so the robot falls behind the reference point.")  # fmt: skip
    assert beyond in line
    inside = differs(number, {"circle": tracking_run(1.0, 0.5), "eight": tracking_run(1.0, 0.5)}, PV)
    assert "the reference stays inside the bounds." in inside and "demands" not in inside
    assert "beyond the paper's own bound 2.5" in differs(number, {k: tracking_run(3.0) for k in runs}, PV, bound=2.5)
    assert "inside the bounds" in differs(number, runs, PV, bound=2.0)  # 2.0 is not beyond 2.0
    scale = 2.0 if number == 12 else 1.0
    if number == 10:
        assert f"ours peak at |e_y| = {0.8:.2f} m and |e_alpha| = {0.2:.2f} rad: " in line
    else:
        shape = "figure-eight" if number == 12 else "circle"
        end, tail = 0.5 * scale * (math.exp(-10) + 1), 0.5 * scale * (np.exp(-T[T >= 6]) + 1).mean()
        assert line.startswith(f"The paper's robot stays on the {shape}; ours ends {end:.2f} m from the reference")
        assert f"(mean {tail:.2f} m over the last 4 s)" in line


def test_fig_13_sets_the_papers_increments_beside_ours():
    inc = {
        m: paper("velocity_disturbance", "velocity-disturbed", "mean(e_v;e_omega)", m)
        - 0.5 * (paper("table2", "velocity-step", "e_v", m) + paper("table2", "velocity-step", "e_omega", m))
        for m in ("IAE", "ISE", "ITSE", "ITAE")
    }
    slow = velocity_run(tau_v=0.6, tau_w=0.3)  # the disturbed run is slower: larger indices
    line = differs(13, {"velocity-disturbed": slow, "velocity-step": velocity_run()}, PV)
    assert line.startswith(
        f"The paper's averages over (e_v, e_omega) with the disturbance exceed its Table 2's by {inc['IAE']:.3g} "
        f"(IAE) and {inc['ITAE']:.3g} (ITAE): in the ratios ITAE/IAE = {inc['ITAE'] / inc['IAE']:.2f} s and "
        f"ITSE/ISE = {inc['ITSE'] / inc['ISE']:.2f} s, the increments sit at the force step's 2 s."
    )
    iae = {k: 0.5 * (tv + tw) for k, (tv, tw) in {"slow": (0.6, 0.3), "step": (0.5, 0.25)}.items()}  # IAE = tau
    itae = {k: 0.5 * (tv**2 + tw**2) for k, (tv, tw) in {"slow": (0.6, 0.3), "step": (0.5, 0.25)}.items()}  # tau^2
    ratio = (itae["slow"] - itae["step"]) / (iae["slow"] - iae["step"])
    increment = iae["slow"] - iae["step"]
    assert f"Ours exceed our velocity-step's by {increment:.3g} (IAE), ITAE/IAE = {ratio:.2f} s;" in line
    paper_iae = paper("velocity_disturbance", "velocity-disturbed", "mean(e_v;e_omega)", "IAE")
    tail = "x the paper's IAE, as in Table 2, from the slow rise of Fig. 8."
    assert line.endswith(f"; our averages themselves are {iae['slow'] / paper_iae:.0f}{tail}")
    helped = differs(13, {"velocity-disturbed": velocity_run(), "velocity-step": slow}, PV)
    assert f"Ours are {iae['slow'] - iae['step']:.3g} below our velocity-step's (IAE): at 2 s" in helped
    assert helped.endswith(
        "at 2 s our robot is still accelerating (Fig. 8), and the force pushes along its motion; our averages "
        f"themselves are {iae['step'] / paper_iae:.0f}{tail}"
    )
    same = differs(13, {"velocity-disturbed": velocity_run(), "velocity-step": velocity_run()}, PV)
    assert " below our velocity-step's (IAE)" in same and "exceed our" not in same  # no increment is no increase
    alone = differs(13, {"velocity-disturbed": slow}, PV)
    assert alone.endswith("the increments sit at the force step's 2 s.")


def test_fig_14_quotes_each_disturbed_runs_iae():
    runs = {"circle-disturbed": tracking_run(), "eight-disturbed": tracking_run(scale=3.0)}
    line = differs(14, runs, PV)
    a, b = 0.4 * (1 - math.exp(-10)) + 4.0, 1.2 * (1 - math.exp(-10)) + 12.0
    assert line.startswith(
        f"The paper's IAE of e_y with the disturbance is 0.02426; ours is {a:.3g} on circle-disturbed and "
        f"{b:.3g} on eight-disturbed: set"
    )


def test_only_figs_8_to_14_and_the_figures_whose_runs_are_all_there():
    with pytest.raises(ValueError, match=r"^the paper's result figures are Figs\. 8-14, got 7$"):
        differs(7, {}, PV)
    assert available({}) == []
    assert available({"velocity-step": 0, "circle": 0}) == [8, 9, 10, 11]
    assert available({"circle-disturbed": 0}) == []  # Fig. 14 needs both disturbed runs
    assert available({name: 0 for _, names in PAPER_FIGURES.values() for name in names}) == list(range(8, 15))
