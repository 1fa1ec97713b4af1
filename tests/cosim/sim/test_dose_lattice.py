"""The dose figures that depend on no grid (analysis/dose.py: ``target_lattice``, ``dose_at``).

Each step's released mass is spread over the area the swath swept in it and evaluated at points laid in each
pass's own frame, so the figures are those of the field, not of a raster: against closed forms (a straight
pass, an arc whose inner and outer doses follow the radius) and metamorphic tests (the same record rigidly
rotated, moved to UTM-size coordinates and offset, hypothesis-driven).
"""

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayer_cosim.analysis.dose import density, dose_at, field_metrics, target_lattice
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.models.field import Field, FieldPlan, Segment, SegmentPath, plan_field

SPRAY = {"pattern": "uniform", "swath": 0.5, "edge": 0.2, "rate": 150.0}


@pytest.mark.parametrize("kind", ["uniform", "trapezoid", "gaussian"])
def test_each_patterns_density_integrates_to_one(kind):
    c = np.linspace(-2, 2, 400001)
    assert np.trapezoid(density(kind, 0.6, 0.2, c), c) == pytest.approx(1.0, abs=1e-5)


def test_a_straight_pass_puts_exactly_the_rate_on_its_band_to_the_edges_and_counts_no_end_caps():
    """Along x at 0.4 m/s, flow for 150 L/ha: every point of the 2 m row's band gets 150 L/ha (the old raster lost
    its edge columns to rounding ties), the target is the band alone (1 m^2), nothing is under-dosed."""
    swath, v, rate = SPRAY["swath"], 0.4, SPRAY["rate"]
    flow = rate / 10000.0 * swath * v
    t = np.arange(0.0, 10.0 + 0.005, 0.01)
    df = pd.DataFrame({"time": t, "x": -1.0 + v * t, "y": 0 * t, "alpha": 0 * t, "m_h": 5.0 - flow * t})
    plan = plan_field(Field(rows=1, length=2.0, lead_in=0.0, run_out=0.0), v, 1.0, swath)
    target = target_lattice(plan, swath)
    assert target.area.sum() == pytest.approx(2.0 * swath, rel=1e-12)
    np.testing.assert_allclose(dose_at(target, df, SPRAY, 1000.0), rate, rtol=1e-9)
    f = field_metrics(df, plan, SPRAY, 1000.0)
    assert f["under_dosed_m2"] == 0.0 and f["dose_cv"] < 1e-9 and f["target_m2"] == pytest.approx(1.0)


def test_on_an_arc_the_dose_follows_the_radius():
    """A circle of radius 2 m at 0.4 m/s, turning left: at offset c the swath sweeps (R - c) / R of the centre's
    ground, so the dose is the straight rate times R / (R - c); the target's area is the annulus'."""
    R, v, swath, rate = 2.0, 0.4, 0.5, 150.0
    flow = rate / 10000.0 * swath * v
    t = np.arange(0.0, 30.0, 0.005)
    a = v / R * t
    df = pd.DataFrame({"time": t, "x": R * np.sin(a), "y": R - R * np.cos(a), "alpha": a, "m_h": 9.0 - flow * t})
    seg = Segment((0.0, 0.0), 0.0, 0.5 * R * 2 * math.pi, radius=R, turn=1, kind="leg")  # half the circle
    plan = FieldPlan(SegmentPath([seg], v), "corners", R, "an arc", ((0.0, seg.length),), 0.0)
    target = target_lattice(plan, swath)
    assert target.area.sum() == pytest.approx(seg.length * swath, rel=1e-12)  # the annulus' half
    dose = dose_at(target, df, {**SPRAY, "swath": swath}, 1000.0)
    np.testing.assert_allclose(dose, rate * R / (R - target.across), rtol=2e-4)  # straight steps of 2 mm


def _moved(df: pd.DataFrame, plan_field_dict: dict, theta: float, shift: tuple[float, float]):
    """The record and its field rigidly rotated by theta about the origin and moved by shift."""
    c, s = math.cos(theta), math.sin(theta)
    out = df.copy()
    out["x"], out["y"] = c * df.x - s * df.y + shift[0], s * df.x + c * df.y + shift[1]
    out["alpha"] = df.alpha + theta
    ox, oy = plan_field_dict["origin"]
    f = {**plan_field_dict, "origin": [c * ox - s * oy + shift[0], s * ox + c * oy + shift[1]]}
    f["heading"] = plan_field_dict["heading"] + theta
    return out, f


@pytest.fixture(scope="module")
def field_run():
    sc = load_scenario("field", {"field.rows": 3})
    return sc, simulate(sc)


FIGURES = ("dose_cv", "under_dosed_m2", "over_dosed_m2", "dose_mean_ratio", "unsprayed_m2", "target_m2")


@pytest.mark.slow
@settings(max_examples=12, deadline=None)
@given(
    theta=st.floats(0.0, math.pi / 2),
    shift=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
    utm=st.booleans(),
)
def test_a_rotated_moved_or_offset_record_gives_the_same_dose_figures(field_run, theta, shift, utm):
    """Before: rotated 37 degrees and moved to UTM, 60 % more under-dosed area (2.19 against 1.37 m^2)."""
    from sprayer_cosim.models.field import plan_for

    sc, r = field_run
    spray, rho = dataclasses.asdict(sc.spray), sc.parameters.rho
    base = field_metrics(r.timeseries, sc.field_plan, spray, rho)
    field = dataclasses.asdict(sc.field)
    shift = (shift[0] + 500_000.0 * utm, shift[1] + 5_600_000.0 * utm)
    df, f = _moved(r.timeseries, field, theta, shift)
    moved = field_metrics(df, plan_for(f, sc.path.margin * sc.mpc.omega_max, sc.spray.swath), spray, rho)
    assert abs(moved["dose_cv"] - base["dose_cv"]) <= 0.002  # 0.2 percentage points
    for name in ("under_dosed_m2", "over_dosed_m2", "unsprayed_m2"):
        assert moved[name] == pytest.approx(base[name], rel=0.05, abs=1e-9), name
    assert moved["target_m2"] == pytest.approx(base["target_m2"], rel=1e-9)
    assert moved["transverse_cv"] == pytest.approx(base["transverse_cv"], rel=1e-4)  # at UTM: 1.4 % off before
    assert moved["rows_completed"] == base["rows_completed"]


@pytest.mark.parametrize("kind", ["gaussian", "trapezoid"])
def test_the_transverse_cv_is_the_patternators_of_the_summed_patterns(kind):
    """Six straight passes one swath apart, driven exactly: the transverse profile is the sum of the patterns'
    densities (computed here on its own), binned at 10 cm over the width every reaching pass covers; its CV is
    the metric's. The gaussian's ripple shows (1.2 % on the built-in field, whose rows also end and turn)."""
    from sprayer_cosim.analysis.dose import PATTERNATOR_BIN, reach

    swath, v, rate, L = 0.75, 0.4, 200.0, 10.0
    spray = {"pattern": kind, "swath": swath, "edge": 0.2, "rate": rate}
    flow = rate / 10000.0 * swath * v
    frames, m_h = [], 20.0
    for k in range(6):  # serpentine: even rows along +x, odd along -x; the tank holds between the passes
        t = np.arange(0.0, (L + 2.0) / v + 1e-9, 0.01)
        x = -1.0 + v * t if k % 2 == 0 else L + 1.0 - v * t
        frames.append(pd.DataFrame({"x": x, "y": 0 * t + 0.75 * k, "alpha": 0 * t + math.pi * (k % 2)}))
        frames[-1]["m_h"] = m_h - flow * t
        m_h = frames[-1]["m_h"].iloc[-1]
    df = pd.concat(frames, ignore_index=True)
    df["time"] = np.arange(len(df)) * 0.01
    plan = plan_field(Field(rows=6, length=L, spacing=0.75, lead_in=0.0, run_out=0.0), v, 1.0, swath)
    f = field_metrics(df, plan, spray, 1000.0)
    # the oracle: the profile at the lattice's offsets across, its bins' means, their CV
    offsets = (np.arange(15 * 6) + 0.5) * 0.05 - 0.375  # across the six bands, from row 1's centreline
    profile = sum(density(kind, swath, 0.2, offsets - 0.75 * k) for k in range(6)) * flow / v
    # the window: from the first column boundary past row 1 + margin to the last before row 6 - margin, in bins
    # of two whole columns (10 cm)
    margin = max(reach(spray) - 0.75 / 2, 0.0)
    lo = -0.375 + math.ceil((margin + 0.375) / 0.05 - 1e-9) * 0.05
    hi = -0.375 + math.floor((0.75 * 5 - margin + 0.375) / 0.05 + 1e-9) * 0.05
    kept = profile[(offsets > lo) & (offsets < hi)]
    per_bin = int(round(PATTERNATOR_BIN / 0.05))
    kept = kept[: kept.size // per_bin * per_bin]
    means = kept.reshape(-1, per_bin).mean(axis=1)
    assert f["transverse_cv"] == pytest.approx(np.std(means) / np.mean(means), rel=1e-6, abs=1e-9)
    if kind == "gaussian":
        assert f["transverse_cv"] > 0.001  # the ripple is there, and measured


@pytest.mark.slow
@pytest.mark.parametrize(
    "heading, origin",
    [(math.radians(37), (512_345.6, 5_612_345.7)), (math.pi / 2, (0.013, -0.021))],
    ids=["37-utm", "90"],
)
def test_the_whole_field_rerun_rotated_and_moved_gives_the_same_figures(field_run, heading, origin):
    """The controller in the loop too (its weights isotropic, W_x = W_y): before, 37 degrees at UTM gave a CV of
    6.08 % against 6.46 %. Measured now: equal to 2e-8 of the CV, the areas and rows equal."""
    sc, r = field_run
    base = r.metrics["field"]
    moved = simulate(load_scenario("field", {"field.rows": 3, "field.heading": heading, "field.origin": list(origin)}))
    f = moved.metrics["field"]
    assert abs(f["dose_cv"] - base["dose_cv"]) <= 0.002 and f["rows_completed"] == base["rows_completed"]
    assert f["transverse_cv"] == pytest.approx(base["transverse_cv"], rel=0.05)
    for name in ("under_dosed_m2", "over_dosed_m2", "unsprayed_m2"):
        assert f[name] == pytest.approx(base[name], rel=0.05, abs=1e-9), name
