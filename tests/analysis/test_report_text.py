"""The report's computed sentences, checked against their inputs without running a simulation.

analysis/consistency.py (the paper's numbers against each other), analysis/findings.py (the comparison words),
analysis/gaps.py (why ours differ) and analysis/files.py (the atomic write): each sentence's numbers and words
are checked against arithmetic done here, and each threshold on both of its sides. What mutation testing of these
modules found unchecked by the report's end-to-end tests (benchmarks/mutation.py).
"""

import math
import os
import stat

import numpy as np
import pandas as pd
import pytest

from sprayer_cosim.analysis.consistency import paper_inconsistencies
from sprayer_cosim.analysis.files import atomic_write_text, umask_mode
from sprayer_cosim.analysis.findings import TIE, controller_findings, factor_counts, relative, tie
from sprayer_cosim.analysis.gaps import gaps
from sprayer_cosim.analysis.tables import paper_values

PV = paper_values()


def printed(table: str, signal: str, metric: str) -> float:
    """The paper's value of one row, as printed."""
    return PV[(PV.table == table) & (PV.signal == signal) & (PV.metric == metric)].value.iloc[0]


def with_values(changes: dict[tuple[str, str, str], float], pv: pd.DataFrame = PV) -> pd.DataFrame:
    """The paper's values with some replaced, keyed by (table, signal, metric)."""
    out = pv.copy()
    for (table, signal, metric), value in changes.items():
        rows = (out.table == table) & (out.signal == signal) & (out.metric == metric)
        assert rows.sum() == 1, (table, signal, metric)
        out.loc[rows, "value"] = value
    return out


# ---------------------------------------------------------------------------------------------- consistency


def test_the_seven_contradictions_of_the_printed_values_with_their_arithmetic():
    found = paper_inconsistencies(PV)
    assert len(found) == 7
    itse, iae_ise, itae, rise, settle, max_v, max_omega = found
    # ITSE/ISE per pose error of Table 3: e_y's 0.01516 / 0.01676 against e_x's and e_alpha's
    r = {s: printed("table3", s, "ITSE") / printed("table3", s, "ISE") for s in ("e_x", "e_y", "e_alpha")}
    assert itse.startswith("**Table 3, ITSE of e_y = 0.01516.** ITSE/ISE")
    assert f"is {r['e_y']:.2f} s for e_y against {r['e_x']:.2f} s, {r['e_alpha']:.2f} s for the other" in itse
    column = [printed("table3", s, "ITSE") for s in ("e_x", "e_y", "e_alpha")]
    assert f"0.001516 would give {r['e_y'] / 10:.2f} s: a decimal point out of place, it seems." in itse
    # the paper's own average was computed with the printed value: the arithmetic, checked here
    assert printed("text", "mean(e_x;e_y;e_alpha)", "ITSE") == pytest.approx(np.mean(column), abs=1e-7)
    assert (f"The paper's own average ITSE, 0.0055179, is the mean of the column with the printed 0.01516 "
            f"({np.mean(column):.7f}; with 0.001516 it would be {np.mean([column[0], column[1] / 10, column[2]]):.7f})"
            ": the value was in the paper's arithmetic") in itse  # fmt: skip
    assert itse.endswith("The tables keep the printed value.")
    assert iae_ise.startswith("**circle-disturbed, IAE of e_alpha = 0.00282** is below its own ISE = 0.01129.")
    assert "Where |e| <= 1 (rad, m or m/s) at every instant, e^2 <= |e|, so ISE <= IAE." in iae_ise
    assert "The paper puts the largest e_alpha of its circle at 0.15 (Fig. 10, before the disturbance)" in iae_ise
    assert iae_ise.endswith("(Ours start elsewhere: our circle begins with e_alpha = pi/2 = 1.57 rad, and e_x = 1 m.)")
    # Fig. 10: e_x >= cos 2t - 1.2 t stays above 0.02 until 0.472 s (the root, checked here by its definition)
    from sprayer_cosim.analysis.consistency import earliest_settling

    root = earliest_settling()
    assert math.cos(2 * root) - 1.2 * root == pytest.approx(0.02, abs=1e-12) and round(root, 3) == 0.472
    assert settle.startswith("**Fig. 10, settling time of e_x = 0.3646 s.**") and "until t = 0.472 s" in settle
    assert max_v.startswith("**Fig. 9, maximum |e_v| = 0.1.**") and "its maximum cannot be 0.1." in max_v
    assert max_omega.startswith("**Fig. 9, maximum |e_omega| = 0.162.**") and "rises 10-90 % in 0.071 s" in max_omega
    assert itae.startswith("**Section 5.1, ITAE of e_y with the disturbance:** the text gives 0.008602 as the")
    assert "two sentences later 0.01081 for the same biggest error" in itae
    assert rise.startswith("**Table 2, IAE of e_v = 0.006463.** From rest to the set-point 1")
    assert "at least the 10-90 % rise time, 0.0723 s by the paper: so IAE >= 0.1 x 0.0723 = 0.00723" in rise
    assert "above the quoted 0.006463. Table 2 and the rise time cannot both hold." in rise


@pytest.mark.slow
def test_each_contradiction_falls_silent_at_its_threshold_and_speaks_beyond_it():
    base = {  # every check silenced: ITSE/ISE all alike, ISE below IAE, one ITAE, IAE above 0.1 t_rise
        ("table3", "e_y", "ITSE"): printed("table3", "e_y", "ISE") * 0.0637,
        ("disturbance", "e_alpha", "IAE"): 0.0282,
        ("text", "e_y", "ITAE"): 0.008602,
        ("table2", "e_v", "IAE"): 0.00723,  # exactly 0.1 x 0.0723: not below it
        ("timedomain", "e_x", "settling_time"): 0.5,
        ("text", "e_v", "max_abs"): 0.9,  # exactly 0.9: a rise from rest can have it
        ("text", "e_omega", "max_abs"): 1.0,
    }
    assert paper_inconsistencies(with_values(base)) == []
    from sprayer_cosim.analysis.consistency import earliest_settling

    bound = earliest_settling()  # settling at the bound holds; below it does not
    assert paper_inconsistencies(with_values(base | {("timedomain", "e_x", "settling_time"): bound})) == []
    (s,) = paper_inconsistencies(with_values(base | {("timedomain", "e_x", "settling_time"): bound - 1e-6}))
    assert s.startswith("**Fig. 10, settling time of e_x")
    other = earliest_settling(0.05, 1.0)  # another band and bound: the root of cos 2t - t = 0.05
    assert math.cos(2 * other) - other == pytest.approx(0.05, abs=1e-12) and 0.49 < other < 0.50
    (s,) = paper_inconsistencies(with_values(base | {("text", "e_v", "max_abs"): 0.8999}))
    assert s.startswith("**Fig. 9, maximum |e_v| = 0.8999.**")
    # ITSE/ISE of one error exactly 5x the largest other: not flagged; a little above: flagged (ratios in powers of
    # two, so that 5x is exact; ISE = 2^-7 stays below each IAE)
    ise = 2.0**-7
    unit = {("table3", s, "ISE"): ise for s in ("e_x", "e_y", "e_alpha")}
    unit |= {("table3", "e_x", "ITSE"): ise / 8, ("table3", "e_alpha", "ITSE"): ise / 16}
    assert paper_inconsistencies(with_values(base | unit | {("table3", "e_y", "ITSE"): 0.625 * ise})) == []
    (s,) = paper_inconsistencies(with_values(base | unit | {("table3", "e_y", "ITSE"): 0.63 * ise}))
    assert s.startswith(f"**Table 3, ITSE of e_y = {0.63 * ise:g}.**") and "0.12 s, 0.06 s for the other errors" in s
    # the odd one is whichever stands apart, not always e_y
    swapped = {("table3", "e_y", "ITSE"): ise / 8, ("table3", "e_x", "ITSE"): ise}
    (s,) = paper_inconsistencies(with_values(base | unit | swapped))
    assert s.startswith(f"**Table 3, ITSE of e_x = {ise:g}.**") and "1.00 s for e_x against 0.12 s, 0.06 s" in s
    # ISE equal to IAE holds; ISE above IAE does not, in every table the check reads
    for table, signal, scenario in (
        ("table2", "e_omega", "velocity-step"),
        ("table3", "e_x", "circle"),
        ("disturbance", "e_y", "circle-disturbed"),
    ):
        iae = printed(table, signal, "IAE")
        assert paper_inconsistencies(with_values(base | {(table, signal, "ISE"): iae})) == []
        (s,) = paper_inconsistencies(with_values(base | {(table, signal, "ISE"): iae * 1.01}))
        assert s.startswith(f"**{scenario}, IAE of {signal} = {iae:g}** is below its own ISE = {iae * 1.01:g}.")
    # a second ITAE different from the table's: flagged; the text's value missing: silent
    (s,) = paper_inconsistencies(with_values(base | {("text", "e_y", "ITAE"): 0.02}))
    assert "the text gives 0.008602" in s and "later 0.02 for" in s
    assert paper_inconsistencies(with_values(base).query("table != 'text'")) == []
    # the rise-time bound, per velocity: e_omega's IAE below 0.1 x omega's rise time
    (s,) = paper_inconsistencies(with_values(base | {("table2", "e_omega", "IAE"): 0.00709}))
    assert s.startswith("**Table 2, IAE of e_omega = 0.00709.**") and "0.1 x 0.071 = 0.00710" in s


@pytest.mark.slow
def test_a_value_the_paper_lacks_reads_as_missing_not_as_another_rows():
    pv = with_values({("table3", "e_y", "ITSE"): 0.0637 * 0.01676})
    pv = pv[~((pv.table == "disturbance") & (pv.signal == "e_alpha"))]  # e_alpha's IAE and ISE both gone
    assert not any("e_alpha" in s for s in paper_inconsistencies(pv))
    # the IAE-ISE check reads its own scenario's row, not another scenario's row of the same name listed first
    for table, signal, metric, value in (
        ("table3", "e_x", "ISE", 1.0),  # would make ISE > IAE
        ("table3", "e_x", "IAE", 1e-9),  # the same
        ("timedomain", "omega", "rise_time", 1.0),  # would put 0.1 t_rise above Table 2's IAE
    ):
        row = {"table": table, "scenario": "elsewhere", "signal": signal, "metric": metric, "value": value}
        stray = pd.concat([pd.DataFrame([row]), pv], ignore_index=True)
        assert paper_inconsistencies(stray) == paper_inconsistencies(pv), (table, signal, metric)
    # a row with no scenario asked for is found whatever its scenario
    moved = PV.copy()  # Table 3's odd ITSE, flagged, under another scenario name: still found and flagged
    moved.loc[(moved.table == "table3") & (moved.signal == "e_y") & (moved.metric == "ITSE"), "scenario"] = "x"
    assert paper_inconsistencies(moved) == paper_inconsistencies(PV) and len(paper_inconsistencies(PV)) == 7


# ---------------------------------------------------------------------------------------------- findings


def test_relative_words_and_their_boundaries():
    assert relative(math.nan, 1.0) == relative(1.0, math.inf) == "not comparable"
    assert relative(1.0, 1.0) == "equal within 0.1 %" and TIE == 1e-3
    assert relative(0.69, 1.0) == "lower by 31 %"
    assert relative(1.5, 1.0) == "higher by 50 %"
    assert relative(1.99, 1.0) == "higher by 99 %"
    assert relative(2.0, 1.0) == "higher by 2x" and relative(2.14, 1.0) == "higher by 2.1x"
    assert relative(1.0, 1000.0) == "lower by 1e+02 %"  # two significant figures: 99.9 % rounds to 1e+02
    assert relative(0.1, 1.0) == "lower by 90 %" and relative(0.5, 2.0) == "lower by 75 %"
    assert relative(4.0, 2.0) == "higher by 2x" and relative(9.0, 2.0) == "higher by 4.5x"  # a ratio, not a product
    assert relative(3.0, 2.0) == "higher by 50 %" and relative(1.5, 1.2) == "higher by 25 %"
    assert tie(999.0, 1000.0) and tie(1000.0, 999.0)  # a difference of exactly TIE times the larger
    assert not tie(998.9, 1000.0) and not tie(1000.0, 998.9)
    assert tie(-1.0, -1.0005) and not tie(-1.0, 1.0)
    assert relative(999.0, 1000.0) == "equal within 0.1 %"


def _comparison_table(mode, mpc, other, t_mpc=2.0, t_other=0.01):
    cols = [c for c, _ in (
        [("IAE e_v [m]", ""), ("IAE e_omega [rad]", "")]
        if mode == "velocity"
        else [("IAE position [m s]", ""), ("IAE e_alpha [rad s]", ""), ("effort [s]", "")]
    )]  # fmt: skip
    rows = [
        {"scenario": "s", "mode": mode, "controller": "LTVMPC", **dict(zip(cols, mpc, strict=True)),
         "controller median [ms]": t_mpc},
        {"scenario": "s", "mode": mode, "controller": "pi", **dict(zip(cols, other, strict=True)),
         "controller median [ms]": t_other},
    ]  # fmt: skip
    return pd.DataFrame(rows)


@pytest.mark.parametrize(
    ("mode", "mpc", "other", "verdict"),
    [
        ("velocity", (1, 1), (2, 3), "So the MPC is better on both of them;"),
        ("tracking", (1, 1, 1), (2, 3, 4), "So the MPC is better on all of them;"),
        ("tracking", (1, 1, 1), (2, 3, 1), "So the MPC is better on all of them but 1, a tie;"),
        ("velocity", (3, 3), (2, 2), "So pi is better on both of them;"),
        ("tracking", (3, 3, 3), (2, 2, 2), "So pi is better on all of them;"),
        ("velocity", (1, 1), (1, 1), "So the two are equal on every signal;"),
        (
            "tracking",
            (1, 3, 1),
            (2, 2, 1),
            "So neither is better on every signal: the MPC on IAE(position), pi on IAE(e_alpha);",
        ),  # fmt: skip
    ],
)
def test_the_comparison_verdict_follows_the_numbers(mode, mpc, other, verdict):
    (s,) = controller_findings(_comparison_table(mode, mpc, other))
    assert s.startswith("**s**: ") and verdict in s
    labels = ("IAE(e_v)", "IAE(e_omega)") if mode == "velocity" else ("IAE(position)", "IAE(e_alpha)", "effort")
    for label, a, b in zip(labels, mpc, other, strict=True):
        assert f"{label} {a:.4g} (MPC) against {b:.4g} (pi), the MPC's {relative(a, b)}" in s
    assert s.endswith("; the MPC costs 200x more time per step (2.00 ms against 0.010 ms).")


def test_the_whole_sentence_of_a_split_verdict():
    (s,) = controller_findings(_comparison_table("tracking", (1, 1, 3), (2, 2, 2)))
    assert s == (
        "**s**: IAE(position) 1 (MPC) against 2 (pi), the MPC's lower by 50 %; IAE(e_alpha) 1 (MPC) against 2 (pi), "
        "the MPC's lower by 50 %; effort 3 (MPC) against 2 (pi), the MPC's higher by 50 %. So neither is better on "
        "every signal: the MPC on IAE(position), IAE(e_alpha), pi on effort; the MPC costs 200x more time per step "
        "(2.00 ms against 0.010 ms)."
    )
    (s,) = controller_findings(_comparison_table("tracking", (3, 3, 1), (2, 2, 2)))
    assert "the MPC on effort, pi on IAE(position), IAE(e_alpha);" in s


def test_the_cost_without_a_time_for_the_other_controller_and_several_scenarios():
    t = _comparison_table("velocity", (1, 1), (2, 2), t_other=0.0)
    (s,) = controller_findings(t)
    assert s.endswith("; the MPC takes 2.00 ms per step.")
    two = pd.concat([t, _comparison_table("velocity", (1, 1), (2, 2)).assign(scenario="b")], ignore_index=True)
    assert [s[:7] for s in controller_findings(two)] == ["**s**: ", "**b**: "]  # in the table's order
    assert "mode" not in t.drop(columns="mode").columns
    (s,) = controller_findings(_comparison_table("tracking", (1, 1, 1), (2, 2, 2)).drop(columns="mode"))
    assert "effort" in s  # no mode column: tracking


def test_factor_counts():
    c = pd.DataFrame({"ratio": [1.0, 0.5, 2.0, 2.01, 0.49, 10.0, 0.1, 9.99, 0.11, math.nan, -1.0, 0.0]})
    assert factor_counts(c) == {"compared": 9, "within_2x": 3, "off_10x": 2, "undefined": 1}


# ---------------------------------------------------------------------------------------------- gaps

FACTS = {
    "full_voltage_rise_time_s": 0.456,
    "full_voltage_time_to_1mps_s": 1.234,
    "mechanical_poles": "[-1.5, -2.5]",
    "circle_v_demand": 2.0,
    "circle_omega_demand": 2.0,
    "bound": 1.2,
    "eight_v_peak": 1.789,
    "top_speed_mps": 1.5,
}


def test_the_gap_sentences_carry_the_facts_and_the_feasible_run():
    t = np.linspace(0, 10, 101)
    e_x = np.where(t < 6, 1.0, 0.03 * (t == 6) + 0.001)  # the largest error from t = 6 s is at 6 s itself
    e_x[-1] = 0.0015  # and the last differs from the one before
    df = pd.DataFrame({"time": t, "e_x": e_x, "e_y": np.full_like(t, 0.002)})
    rise, bounds, feasible, indices = gaps(FACTS, {"circle-feasible": df})
    assert "take 0.46 s to go from 0.1 to 0.9 m/s and need 1.23 s to reach 1 m/s" in rise
    assert "(mechanical poles [-1.5, -2.5])" in rise
    assert "asks for v = 2.00 m/s and omega = 2.00 rad/s, beyond its own bounds |v|, |omega| <= 1.2;" in bounds
    assert "the figure-eight peaks at 1.79 m/s. The robot's full-voltage straight speed is 1.50 m/s." in bounds
    assert (
        f"position error {np.hypot(0.031, 0.002):.3f} m max from t = 6 s, {np.hypot(0.0015, 0.002):.4f} m" in feasible
    )
    assert indices == (
        "**Integral indices.** The paper's indices for velocity tracking are of order 0.005; with a start at rest "
        "and a 1 m/s step, the IAE of e_v cannot be below about the area under the fastest possible response, "
        "which the rise time above puts near 1 m. Our larger values follow from the physics, not from tuning."
    )
    only = gaps({}, {})
    assert only == [indices]  # no facts, no feasible run: the physics sentence alone


# ---------------------------------------------------------------------------------------------- files


def test_the_atomic_write_gives_the_umask_mode_and_leaves_nothing_on_failure(tmp_path):
    old = os.umask(0o027)
    try:
        assert umask_mode() == 0o640 and umask_mode(0o777) == 0o750
        atomic_write_text(tmp_path / "a.txt", "hello")
        assert (tmp_path / "a.txt").read_text() == "hello"
        assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o640
    finally:
        os.umask(old)
    assert os.umask(old) == old  # the umask is left as it was
    os.umask(old)

    class Unprintable:
        def __str__(self):
            raise RuntimeError("cannot")

    old = os.umask(0)
    try:
        assert umask_mode() == 0o666  # read and write for all, never execute
        atomic_write_text(tmp_path / "c.txt", "x")
        assert stat.S_IMODE((tmp_path / "c.txt").stat().st_mode) == 0o666
    finally:
        os.umask(old)
    (tmp_path / "c.txt").unlink()
    with pytest.raises(TypeError):
        atomic_write_text(tmp_path / "b.txt", Unprintable())  # the write fails half-way
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]  # no temporary file, no b.txt
    atomic_write_text(tmp_path / "a.txt", "again")  # replaces
    assert (tmp_path / "a.txt").read_text() == "again"


def test_the_temporary_file_is_a_hidden_sibling_so_the_rename_stays_on_one_file_system(tmp_path, monkeypatch):
    renamed = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda a, b: (renamed.append((a, b)), real(a, b)))
    atomic_write_text(tmp_path / "report.md", "text")
    ((src, dst),) = renamed
    assert os.path.dirname(src) == str(tmp_path) and dst == tmp_path / "report.md"
    assert os.path.basename(src).startswith(".report.md.")


def test_a_run_on_a_processor_says_what_its_steps_cost_there():
    from sprayer_cosim.analysis.sections import pil_sentence

    pil = {
        "target": "cortex-m7",
        "instructions_median": 795_920.0,
        "instructions_max": 1_206_440.0,
        "stack_high_water_bytes": 10_652.0,
        "budget": {"board": "an STM32F7 at 216 MHz", "clock_hz": 216e6, "worst_share_of_Ts": 1_206_440 / 216e6 / 0.1},
    }
    said = pil_sentence({"pil": pil})
    assert "ran on the cortex-m7 target" in said and "0.80 million instructions (median), 1.21 million" in said
    assert "5.6 % of Ts on an STM32F7 at 216 MHz" in said and "an estimate" in said
    assert pil_sentence({"pil": {"target": "aarch64", "instructions_max": None}}).endswith("(processor-in-the-loop).")
    assert pil_sentence({}) == ""
    host = {"target": "host", "instructions_max": None, "step_seconds_median": 31.2e-6, "step_seconds_p95": 5.4e-5}
    said = pil_sentence({"pil": {**host, "interior_point_handovers": 0}})
    assert said.endswith("a step took 31 us by its clock (median; p95 54 us).") and "interior point" not in said
    said = pil_sentence({"pil": {**pil, "interior_point_handovers": 2}})
    assert said.endswith("; 2 of its QPs went from the active set to the interior point.")
