"""analysis/figures.py on made-up runs: what each panel draws, from which column, in which style, and the files.

The report's end-to-end tests (tests/cosim/batch/test_reproduce.py) look at the figures of a full `cosim reproduce` as
images; here each figure is built from a run whose every column holds different numbers, so that a panel drawing the
wrong column, a bound at the wrong place, a lost label or style, or a file without its name shows at once.
"""

import io
import math
import pickle
import re
import sys

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from PIL import Image

from sprayer_cosim.analysis import figures
from sprayer_cosim.analysis.figures import (
    controllers_figure,
    figure_path,
    paper_figure,
    path_following_figure,
    png_title,
    render,
    render_figures,
    run_figure,
    save,
)

COLUMNS = ("x", "y", "x_ref", "y_ref", "v", "v_ref", "omega", "omega_ref", "e_x", "e_y", "e_alpha", "e_v",
           "e_omega", "u_L", "u_R", "i_L", "i_R", "m_h", "F_d", "T_d", "e_lat")  # fmt: skip


def run(seed: int = 0, n: int = 41, **columns) -> pd.DataFrame:
    """A run whose every column holds its own random numbers (so no two panels can draw the same line)."""
    rng = np.random.default_rng(seed)
    df = pd.DataFrame({"time": np.linspace(0.0, 4.0, n)} | {c: rng.uniform(-0.9, 0.9, n) for c in COLUMNS})
    df["solve_time"] = np.where(np.arange(n) % 4 == 0, rng.uniform(1e-3, 5e-3, n), np.nan)
    df.loc[0, "solve_time"] = 0.25  # the first step builds the controller
    for k, v in columns.items():
        df[k] = v
    return df


def hexcolor(c) -> str:
    return matplotlib.colors.to_hex(c)


def styles(ax) -> dict[str, tuple]:
    """Each labelled line of ``ax`` as label -> (colour, line style, line width, draw style)."""
    return {
        line.get_label(): (hexcolor(line.get_color()), line.get_linestyle(), line.get_linewidth(), line.get_drawstyle())
        for line in ax.lines
        if not line.get_label().startswith("_")
    }


def data(ax, label: str) -> tuple[np.ndarray, np.ndarray]:
    (line,) = [line for line in ax.lines if line.get_label() == label]
    return np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)


def horizontal(ax) -> dict[float, tuple]:
    """The horizontal lines across ``ax`` (axhline), by height: (colour, style, width)."""
    return {
        float(line.get_ydata()[0]): (hexcolor(line.get_color()), line.get_linestyle(), line.get_linewidth())
        for line in ax.lines
        if line.get_label().startswith("_")
        and list(line.get_xdata()) == [0, 1]
        and line.get_ydata()[0] == line.get_ydata()[1]
    }


def legend(ax) -> tuple[int, float]:
    """Where ``ax``'s legend goes (matplotlib's code, 0 for best) and its font size."""
    leg = ax.get_legend()
    assert leg is not None, ax.get_title()
    sizes = {t.get_fontsize() for t in leg.get_texts()}
    assert len(sizes) == 1
    return leg._loc, sizes.pop()


def labels(ax) -> tuple[str, str, str]:
    return ax.get_xlabel(), ax.get_ylabel(), ax.get_title()


C = [hexcolor(f"C{k}") for k in range(5)]
RED, BLACK, GREY = hexcolor("r"), hexcolor("k"), hexcolor("0.45")  # grey: the bounds, never a signal's colour


#: a user's style, unlike matplotlib's defaults in what the figures fix for themselves (the legend's place, the
#: title sizes, the widths of the lines they draw thinner or thicker): the figures must not depend on the defaults
STYLE = {"legend.loc": "upper left", "lines.linewidth": 2.5, "font.size": 11.0}
LW = STYLE["lines.linewidth"]  # the lines whose width is left to the user's style


@pytest.fixture(autouse=True)
def _style():
    with matplotlib.rc_context(STYLE):
        yield
    plt.close("all")


def assert_time_axis(a, time):
    """Every labelled line of ``a`` is drawn against ``time``."""
    lines = [line for line in a.lines if not line.get_label().startswith("_")]
    assert lines and all(np.array_equal(line.get_xdata(), time) for line in lines), a.get_title()


def assert_path_panel(a, df, label, color, reference=True):
    x, y = data(a, label)
    assert np.array_equal(x, df["x"]) and np.array_equal(y, df["y"])
    assert styles(a)[label] == (color, "-", 1.5, "default")
    if reference:
        xr, yr = data(a, "reference")
        assert np.array_equal(xr, df["x_ref"]) and np.array_equal(yr, df["y_ref"])
        assert styles(a)["reference"] == (BLACK, "--", 1.0, "default")
    starts = [line for line in a.lines if line.get_marker() == "o" and hexcolor(line.get_color()) == color]
    assert len(starts) == 1 and starts[0].get_markersize() == 4 and starts[0].get_linestyle() == "None"
    assert list(starts[0].get_xdata()) == [df["x"].iloc[0]] and list(starts[0].get_ydata()) == [df["y"].iloc[0]]
    assert labels(a) == ("x [m]", "y [m]", "Path in the plane (equal scale)")
    assert a.get_aspect() == 1.0 and a.get_adjustable() == "datalim"


def assert_velocity_panel(a, df):
    """v and omega, each beside its reference, against time."""
    for col, label, style in (
        ("v", "v [m/s]", (C[0], "-", LW, "default")),
        ("v_ref", "v reference", (C[0], "--", 1.0, "default")),
        ("omega", "omega [rad/s]", (C[1], "-", LW, "default")),
        ("omega_ref", "omega reference", (C[1], "--", 1.0, "default")),
    ):
        assert np.array_equal(data(a, label)[1], df[col]) and styles(a)[label] == style
        assert np.array_equal(data(a, label)[0], df["time"])
    # the references' dashes interleave, so two equal references still show both colours
    refs = {line.get_label(): line._unscaled_dash_pattern for line in a.lines if "reference" in line.get_label()}
    assert refs == {"v reference": (0, (4.0, 4.0)), "omega reference": (4, (4.0, 4.0))}
    assert (a.get_xlabel(), a.get_ylabel()) == ("time [s]", "[m/s] or [rad/s]")


def assert_bound_text(a, bound):
    (text,) = [t for t in a.texts if t.get_text() == f"bound {bound:g} "]
    assert text.get_position() == (1.0, bound) and hexcolor(text.get_color()) == GREY
    assert (text.get_va(), text.get_ha(), text.get_fontsize()) == ("bottom", "right", 7)
    # drawn at the axes' right edge and at the bound's height, whatever the data's x range
    assert np.allclose(text.get_transform().transform((1.0, bound)), a.get_yaxis_transform().transform((1.0, bound)))


def test_a_figure_file_keeps_the_whole_name_dots_included(tmp_path):
    assert figure_path(tmp_path, "circle.kanayama-pi") == tmp_path / "circle.kanayama-pi.png"
    assert figure_path(str(tmp_path), "a.b.c") == tmp_path / "a.b.c.png"


def test_the_run_figure_draws_each_panel_from_its_own_columns():
    df = run()
    fig = run_figure(df, "circle.kanayama-pi", "a circle", v_max=1.5, omega_max=2.0, u_max=0.8)
    ax = np.array(fig.axes[:8]).reshape(4, 2)
    assert len(fig.axes) == 9  # the disturbance has its own axis
    assert tuple(fig.get_size_inches()) == (12.0, 14.0)
    p = fig.subplotpars
    assert (p.left, p.right, p.bottom, p.top, p.hspace, p.wspace) == (0.07, 0.98, 0.05, 0.93, 0.42, 0.3)
    assert fig._suptitle.get_text() == "circle.kanayama-pi: a circle"
    assert_path_panel(ax[0, 0], df, "robot (FMU)", C[0])
    a = ax[0, 1]
    assert_velocity_panel(a, df)
    assert horizontal(a) == {b: (GREY, ":", 0.8) for b in (-1.5, 1.5, -2.0, 2.0)}
    assert_bound_text(a, 1.5)
    assert_bound_text(a, 2.0)
    assert labels(a) == ("time [s]", "[m/s] or [rad/s]", "Linear and angular velocity")
    a = ax[1, 0]
    assert [line.get_label() for line in a.lines if not line.get_label().startswith("_")] == [
        "e_x [m]", "e_y [m]", "e_alpha [rad]"]  # fmt: skip
    for k, col in enumerate(("e_x", "e_y", "e_alpha")):
        assert np.array_equal(data(a, f"{col} [{'rad' if col == 'e_alpha' else 'm'}]")[1], df[col])
        assert hexcolor(a.lines[k].get_color()) == C[k]
    assert horizontal(a) == {0.0: (BLACK, "-", 0.5)}
    assert labels(a) == ("time [s]", "reference - robot", "Pose errors")
    a = ax[1, 1]
    assert np.array_equal(data(a, "e_v [m/s]")[1], df["e_v"])
    assert np.array_equal(data(a, "e_omega [rad/s]")[1], df["e_omega"])
    assert horizontal(a) == {0.0: (BLACK, "-", 0.5)}
    assert labels(a) == ("time [s]", "reference - robot", "Velocity errors")
    a = ax[2, 0]
    assert styles(a) == {"u_L": (C[0], "-", LW, "steps-post"), "u_R": (C[1], "-", LW, "steps-post")}
    assert np.array_equal(data(a, "u_L")[1], df["u_L"]) and np.array_equal(data(a, "u_R")[1], df["u_R"])
    assert horizontal(a) == {-0.8: (GREY, ":", 0.8), 0.8: (GREY, ":", 0.8)} and not a.texts  # no bound text here
    assert labels(a) == ("time [s]", "duty [1] (voltage / U_0)", "Motor duties and their bounds")
    assert a.get_ylim() == (-1.1, 1.1)
    a = ax[2, 1]
    assert np.array_equal(data(a, "i_L")[1], df["i_L"]) and np.array_equal(data(a, "i_R")[1], df["i_R"])
    assert labels(a) == ("time [s]", "current [A]", "Motor currents")
    a = ax[3, 0]
    (tank,) = a.lines
    assert np.array_equal(tank.get_ydata(), df["m_h"]) and hexcolor(tank.get_color()) == C[2]
    assert labels(a) == ("time [s]", "herbicide mass [kg]", "Tank contents and disturbance")
    b = fig.axes[8]
    force, torque = b.lines  # both disturbances, each in its own colour (the yaw torque too)
    assert np.array_equal(force.get_ydata(), df["F_d"]) and hexcolor(force.get_color()) == C[3]
    assert np.array_equal(torque.get_ydata(), df["T_d"]) and hexcolor(torque.get_color()) == C[4]
    assert force.get_linewidth() == torque.get_linewidth() == 1.0
    assert (force.get_label(), torque.get_label()) == ("F_d [N]", "T_d [N m]") and legend(b) == (0, 7)
    assert b.get_ylabel() == "disturbance F_d [N], T_d [N m]" and hexcolor(b.yaxis.label.get_color()) == C[3]
    for a in (ax[0, 0], ax[0, 1], ax[1, 0], ax[1, 1], ax[2, 0], ax[2, 1]):
        assert legend(a) == (0, 7)
    assert ax[3, 0].get_legend() is None
    for a in (ax[0, 1], ax[1, 0], ax[1, 1], ax[2, 0], ax[2, 1]):
        assert_time_axis(a, df["time"])
    assert np.array_equal(tank.get_xdata(), df["time"]) and np.array_equal(force.get_xdata(), df["time"])
    # a yaw torque alone is drawn too (it used to be left out), with its own label and colour, no legend
    alone = run_figure(run(F_d=0.0), "r").axes[8]
    (torque,) = alone.lines
    assert np.array_equal(torque.get_ydata(), df["T_d"]) and alone.get_ylabel() == "disturbance T_d [N m]"
    assert hexcolor(alone.yaxis.label.get_color()) == C[4] and alone.get_legend() is None


@pytest.mark.slow
def test_the_run_figures_controller_time_sets_the_first_step_apart():
    df = run()
    df.loc[0, "solve_time"] = 0.999  # in ms to three digits: 999
    df.loc[4, "e_lat"] = math.nan  # a gap in another column hides no controller step
    a = run_figure(df, "r").axes[7]
    recorded = df.dropna(subset=["solve_time"])
    assert len(recorded) == 11
    (line,) = a.lines
    assert np.array_equal(line.get_xdata(), recorded["time"].iloc[1:])
    assert np.allclose(line.get_ydata(), 1e3 * recorded["solve_time"].iloc[1:], rtol=1e-15)
    assert (line.get_marker(), line.get_linestyle(), line.get_markersize()) == (".", "None", 3)
    assert labels(a) == ("time [s]", "controller time [ms]", "Controller time per control step, after the first")
    assert a.get_ylim() == pytest.approx((0.0, 1.2e3 * recorded["solve_time"].iloc[1:].max()), rel=1e-12)
    (note,) = a.texts  # the first step's time, with no claim that it built anything (a cache may have)
    assert note.get_text() == "first step: 999 ms (above this scale)"
    assert note.xy == (0.02, 0.95) and note.xycoords == "axes fraction"
    assert (note.get_va(), note.get_fontsize(), hexcolor(note.get_color())) == ("top", 7, hexcolor("0.2"))
    assert a.get_legend() is None  # no legend to cover the points
    low = run()
    low.loc[0, "solve_time"] = 1e-3  # a first step within the scale is not said to be above it
    assert run_figure(low, "r").axes[7].texts[0].get_text() == "first step: 1 ms"
    # only the first step recorded: no other points, and the limits are matplotlib's own
    one = run_figure(run(solve_time=[0.0125] + [math.nan] * 40), "r").axes[7]
    assert len(one.lines[0].get_xdata()) == 0
    assert one.texts[0].get_text() == "first step: 12.5 ms"
    none = run_figure(run(solve_time=math.nan), "r").axes[7]
    assert none.get_title() == "Controller time per control step (none recorded)" and not none.lines
    assert not none.texts and none.get_legend() is None


def test_the_run_figure_without_a_disturbance_and_with_one_bound_for_both_velocities():
    df = run(F_d=0.0, T_d=0.0)
    fig = run_figure(df, "velocity-step", v_max=1.2, omega_max=1.2)
    assert len(fig.axes) == 8 and fig._suptitle.get_text() == "velocity-step"
    a = fig.axes[1]
    assert horizontal(a) == {-1.2: (GREY, ":", 0.8), 1.2: (GREY, ":", 0.8)}
    assert [t.get_text() for t in a.texts] == ["bound 1.2 "]
    assert horizontal(fig.axes[4]) == {-1.0: (GREY, ":", 0.8), 1.0: (GREY, ":", 0.8)}  # u_max's default
    assert len(run_figure(df.drop(columns="F_d"), "r").axes) == 8
    defaults = run_figure(run(), "r").axes[1]  # the paper's 1.2 for both
    assert set(horizontal(defaults)) == {-1.2, 1.2}


def test_the_controllers_figure_in_tracking_mode_puts_every_controller_on_the_same_axes():
    a_run, b_run = run(1), run(2)
    fig = controllers_figure({"MPC": a_run, "kanayama-pi": b_run}, "circle")
    ax = np.array(fig.axes).reshape(2, 2)
    assert tuple(fig.get_size_inches()) == (12.0, 8.5)
    p = fig.subplotpars
    assert (p.left, p.right, p.bottom, p.top, p.hspace, p.wspace) == (0.07, 0.98, 0.07, 0.91, 0.32, 0.3)
    assert fig._suptitle.get_text() == "circle: MPC against kanayama-pi"
    assert_path_panel(ax[0, 0], a_run, "MPC", C[0])
    assert_path_panel(ax[0, 0], b_run, "kanayama-pi", C[1], reference=False)
    assert [line.get_label() for line in ax[0, 0].lines].count("reference") == 1  # the first run's only
    assert np.array_equal(data(ax[0, 0], "reference")[0], a_run["x_ref"])
    for label, df, color in (("MPC", a_run, C[0]), ("kanayama-pi", b_run, C[1])):
        assert np.allclose(data(ax[0, 1], label)[1], np.hypot(df["e_x"], df["e_y"]), rtol=1e-15)
        assert np.array_equal(data(ax[1, 0], label)[1], df["e_alpha"])
        assert np.allclose(data(ax[1, 1], label)[1], df["u_L"].abs() + df["u_R"].abs(), rtol=1e-15)
        assert np.array_equal(data(ax[1, 1], label)[0], df["time"])
        assert styles(ax[0, 1])[label] == (color, "-", LW, "default")
        assert styles(ax[1, 1])[label] == (color, "-", 1.0, "default")
    assert labels(ax[0, 1]) == ("time [s]", "|(e_x, e_y)| [m]", "Position error")
    assert labels(ax[1, 0]) == ("time [s]", "e_alpha [rad]", "Heading error")
    assert labels(ax[1, 1]) == ("time [s]", "|u_L| + |u_R| [1]", "Effort (sum of the duty magnitudes)")
    assert all(legend(a) == (0, 7) for a in ax.flat)
    for a in list(ax.flat)[1:]:
        assert_time_axis(a, a_run["time"])


def test_the_controllers_figure_in_velocity_mode_shows_the_speeds_and_their_errors():
    a_run, b_run, c_run = run(1), run(2), run(3)
    fig = controllers_figure({"A": a_run, "B": b_run, "C": c_run}, "velocity-step", mode="velocity")
    ax = np.array(fig.axes).reshape(2, 2)
    assert fig._suptitle.get_text() == "velocity-step: A against B against C"
    for k, (label, df) in enumerate((("A", a_run), ("B", b_run), ("C", c_run))):
        assert np.array_equal(data(ax[0, 0], f"v, {label}")[1], df["v"])
        assert np.array_equal(data(ax[0, 1], f"omega, {label}")[1], df["omega"])
        assert np.array_equal(data(ax[1, 0], label)[1], df["e_v"])
        assert np.array_equal(data(ax[1, 1], label)[1], df["e_omega"])
        assert styles(ax[1, 1])[label][0] == styles(ax[0, 0])[f"v, {label}"][0] == C[k]
    for a, col in ((ax[0, 0], "v_ref"), (ax[0, 1], "omega_ref")):
        assert np.array_equal(data(a, "reference")[1], a_run[col])  # once, from the first run
        assert styles(a)["reference"] == (BLACK, "--", 1.0, "default")
    assert labels(ax[0, 0]) == ("time [s]", "v [m/s]", "Linear velocity")
    assert labels(ax[0, 1]) == ("time [s]", "omega [rad/s]", "Angular velocity")
    assert labels(ax[1, 0]) == ("time [s]", "e_v [m/s]", "Linear velocity error")
    assert labels(ax[1, 1]) == ("time [s]", "e_omega [rad/s]", "Angular velocity error")
    assert all(legend(a) == (0, 7) for a in ax.flat)
    for a in ax.flat:
        assert_time_axis(a, a_run["time"])


def test_the_path_following_figure_sets_the_two_runs_side_by_side():
    timed, followed = run(1), run(2, time=np.linspace(0.0, 8.0, 41))  # followed as a path over a longer time
    fig = path_following_figure(timed, followed, "eight")
    ax = fig.axes
    assert len(ax) == 3 and tuple(fig.get_size_inches()) == (14.0, 4.6)
    boxes = [a.get_position() for a in ax]  # side by side, left to right
    assert len({b.y0 for b in boxes}) == 1 and boxes[0].x1 < boxes[1].x0 < boxes[1].x1 < boxes[2].x0
    for a, label, df in ((ax[1], "in time: from the reference point", timed),
                         (ax[1], "as a path: from the path (lateral)", followed), (ax[2], "in time", timed),
                         (ax[2], "as a path", followed), (ax[2], "governed reference", followed)):  # fmt: skip
        assert np.array_equal(data(a, label)[0], df["time"]), label
    p = fig.subplotpars
    assert (p.left, p.right, p.bottom, p.top, p.wspace) == (0.05, 0.98, 0.13, 0.84, 0.28)
    assert fig._suptitle.get_text() == "eight: tracked in time against followed as a path"
    assert_path_panel(ax[0], timed, "in time", C[0])
    assert_path_panel(ax[0], followed, "as a path", C[1], reference=False)
    assert [line.get_label() for line in ax[0].lines].count("reference") == 1
    near = "in time: from the reference point"
    assert np.allclose(data(ax[1], near)[1], np.hypot(timed["e_x"], timed["e_y"]), rtol=1e-15)
    assert np.array_equal(data(ax[1], "as a path: from the path (lateral)")[1], followed["e_lat"].abs())
    assert styles(ax[1]) == {
        near: (C[0], "-", LW, "default"),
        "as a path: from the path (lateral)": (C[1], "-", LW, "default"),
    }
    assert ax[1].get_yscale() == "log"
    assert labels(ax[1]) == ("time [s]", "[m]", "Distance from the reference")
    assert np.array_equal(data(ax[2], "in time")[1], timed["v"])
    assert np.array_equal(data(ax[2], "as a path")[1], followed["v"])
    assert np.array_equal(data(ax[2], "governed reference")[1], followed["v_ref"])
    assert styles(ax[2]) == {"in time": (C[0], "-", LW, "default"), "as a path": (C[1], "-", LW, "default"),
                             "governed reference": (C[1], "--", 1.0, "default")}  # fmt: skip
    assert horizontal(ax[2]) == {-1.2: (GREY, ":", 0.8), 1.2: (GREY, ":", 0.8)}
    assert_bound_text(ax[2], 1.2)
    assert labels(ax[2]) == ("time [s]", "v [m/s]", "Ground speed")
    assert all(legend(a) == (0, 7) for a in ax)


def grid(a) -> tuple[bool, float]:
    line = a.xaxis.get_gridlines()[0]
    return line.get_visible(), line.get_alpha()


@pytest.mark.parametrize("number", [8, 13])
def test_the_paper_figures_of_the_velocities(number):
    df = run()
    fig = paper_figure(number, {"velocity-step": df, "unused": run(5)}, "the caption")
    (a, *twin) = fig.axes
    assert tuple(fig.get_size_inches()) == (7.0, 4.8)
    assert fig._suptitle.get_text() == f"Fig. {number} (velocity-step, unused): the caption"
    assert fig._suptitle.get_fontsize() == 10
    assert_velocity_panel(a, df)
    assert horizontal(a) == {-1.2: (GREY, ":", 0.8), 1.2: (GREY, ":", 0.8)}
    assert_bound_text(a, 1.2)
    assert labels(a) == ("time [s]", "[m/s] or [rad/s]", "")
    assert legend(a) == (0, 7) and grid(a) == (True, 0.3)
    assert_time_axis(a, df["time"])
    p = fig.subplotpars
    if number == 8:
        assert not twin and (p.left, p.right, p.bottom, p.top) == (0.1, 0.97, 0.12, 0.84)
        return
    (b,) = twin  # Fig. 13 shows the force on its own axis, with room for it
    (force,) = b.lines
    assert np.array_equal(force.get_ydata(), df["F_d"]) and hexcolor(force.get_color()) == C[3]
    assert np.array_equal(force.get_xdata(), df["time"])
    assert force.get_linewidth() == 1.0 and b.get_ylabel() == "F_d [N]"
    assert hexcolor(b.yaxis.label.get_color()) == C[3]
    assert {hexcolor(t.get_color()) for t in b.yaxis.get_ticklabels()} == {C[3]}
    assert C[3] not in {hexcolor(t.get_color()) for t in b.xaxis.get_ticklabels()}  # the time axis keeps its colour
    assert p.right == 0.88
    assert len(paper_figure(13, {"velocity-disturbed": run(F_d=0.0)}, "c").axes) == 1  # no force, no axis


def test_the_paper_figures_of_the_errors_and_paths():
    df = run()
    a = paper_figure(9, {"velocity-step": df}, "c").axes[0]
    assert np.array_equal(data(a, "e_v [m/s]")[1], df["e_v"])
    assert np.array_equal(data(a, "e_omega [rad/s]")[1], df["e_omega"])
    assert horizontal(a) == {0.0: (BLACK, "-", 0.5)}
    assert labels(a) == ("time [s]", "reference - robot", "") and legend(a) == (0, 7) and grid(a) == (True, 0.3)
    assert_time_axis(a, df["time"])
    a = paper_figure(10, {"circle": df}, "c").axes[0]
    for k, col in enumerate(("e_x", "e_y", "e_alpha")):
        assert np.array_equal(data(a, col)[1], df[col]) and np.array_equal(data(a, col)[0], df["time"])
        assert styles(a)[col][0] == C[k]
    assert horizontal(a) == {0.0: (BLACK, "-", 0.5)}
    assert labels(a) == ("time [s]", "[m] or [rad]", "") and legend(a) == (0, 7)
    assert_time_axis(a, df["time"])
    for number in (11, 12):
        fig = paper_figure(number, {"eight": df}, "the path")
        assert_path_panel(fig.axes[0], df, "robot (FMU)", C[0])
        assert fig._suptitle.get_text() == f"Fig. {number} (eight): the path" and grid(fig.axes[0]) == (True, 0.3)


def test_the_paper_figure_14_puts_each_disturbed_run_on_its_own_axes():
    one, two = run(1), run(2)
    fig = paper_figure(14, {"circle-disturbed": one, "eight-disturbed": two}, "c")
    assert tuple(fig.get_size_inches()) == (11.0, 4.8) and len(fig.axes) == 2
    assert fig.subplotpars.wspace == 0.25
    for a, name, df in zip(fig.axes, ("circle-disturbed", "eight-disturbed"), (one, two), strict=True):
        for col in ("e_x", "e_y", "e_alpha"):
            assert np.array_equal(data(a, col)[1], df[col])
        (step,) = [line for line in a.lines if line.get_label().startswith("_")]
        assert list(step.get_xdata()) == [2.0, 2.0]
        assert (hexcolor(step.get_color()), step.get_linestyle(), step.get_linewidth()) == (C[3], ":", 0.8)
        assert labels(a) == ("time [s]", "[m] or [rad]", f"{name} (force step at 2 s)")
        assert_time_axis(a, df["time"])
        assert legend(a) == (0, 7) and grid(a) == (True, 0.3)


def test_the_paper_figure_14_is_of_two_runs_exactly():
    with pytest.raises(ValueError, match="zip"):
        paper_figure(14, {"circle-disturbed": run(1), "eight-disturbed": run(2), "another": run(3)}, "c")


@pytest.mark.parametrize("number", [7, 15])
def test_a_figure_the_paper_does_not_have_is_refused(number):
    with pytest.raises(ValueError, match=f"the paper's results are Figs. 8-14, got {number}"):
        paper_figure(number, {"circle": run()}, "c")


@pytest.mark.slow
def test_save_writes_the_png_with_its_name_and_leaves_nothing_else(tmp_path):
    fig = run_figure(run(), "circle.kanayama-pi")
    other = plt.figure()  # the current figure is another one
    out = save(fig, tmp_path / "deep" / "er" / "circle.kanayama-pi.png", "circle.kanayama-pi", "a circle")
    assert out == tmp_path / "deep" / "er" / "circle.kanayama-pi.png"
    assert [p.name for p in out.parent.iterdir()] == [out.name]  # no partial file left
    assert not plt.fignum_exists(fig.number) and plt.fignum_exists(other.number)  # that one closed, only
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size == (12 * 80, 14 * 80)  # figures.DPI
        assert im.text == {"Title": "circle.kanayama-pi", "Description": "a circle", "Software": "sprayer-cosim"}
    assert png_title(out) == png_title(str(out)) == png_title(out.read_bytes()) == "circle.kanayama-pi"
    with Image.open(save(plt.figure(), tmp_path / "b.png", "b")) as im:
        assert im.text["Description"] == ""
    buf = io.BytesIO()
    plt.figure().savefig(buf, format="png", metadata={"Software": "x"})
    assert png_title(buf.getvalue()) is None


def test_a_save_that_fails_leaves_no_file_and_closes_the_figure(tmp_path, monkeypatch):
    fig = plt.figure()

    def broken(path, **kwargs):
        open(path, "wb").write(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(fig, "savefig", broken)
    with pytest.raises(OSError, match="disk full"):
        save(fig, tmp_path / "a.png", "a")
    assert list(tmp_path.iterdir()) == [] and not plt.fignum_exists(fig.number)


@pytest.mark.slow
def test_render_dispatches_each_kind(tmp_path):
    df = run()
    jobs = [
        ("run", (df, "r"), tmp_path / "r.png", "r", "d"),
        ("controllers", ({"A": df}, "s"), tmp_path / "c.png", "c", ""),
        ("paper", (10, {"circle": df}, "cap"), tmp_path / "p.png", "p", "cap"),
        ("path", (df, df, "circle"), tmp_path / "t.png", "t", "t"),
    ]
    sizes = {"r": (960, 1120), "c": (960, 680), "p": (560, 384), "t": (1120, 368)}
    for job in jobs:
        assert render(job) == job[2]
        with Image.open(job[2]) as im:
            assert im.size == sizes[job[3]] and im.text["Title"] == job[3] and im.text["Description"] == job[4]


def jobs_of(tmp_path, kinds: str) -> list[tuple]:
    df = run(n=9)
    args = {"run": (df, "r"), "paper": (10, {"circle": df}, "cap")}
    kind = {"r": "run", "p": "paper"}
    return [(kind[k], args[kind[k]], tmp_path / f"{k}{i}.png", f"{k}{i}", "") for i, k in enumerate(kinds)]


def test_few_jobs_or_one_worker_draw_here_in_order(tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(figures, "render", lambda job: drawn.append(job[3]) or job[2])
    jobs = jobs_of(tmp_path, "rprp")
    assert render_figures(jobs, workers=2) == [j[2] for j in jobs]  # four jobs: no helper is worth starting
    assert render_figures(jobs_of(tmp_path, "rprprp"), workers=1) == [j[2] for j in jobs_of(tmp_path, "rprprp")]
    assert render_figures(jobs_of(tmp_path, "rprprp")) == [j[2] for j in jobs_of(tmp_path, "rprprp")]  # one
    assert drawn == ["r0", "p1", "r2", "p3", "r0", "p1", "r2", "p3", "r4", "p5", "r0", "p1", "r2", "p3", "r4", "p5"]


@pytest.mark.slow
def test_a_helper_process_draws_its_share_of_the_jobs(tmp_path, monkeypatch):
    here = []
    real = figures.render
    monkeypatch.setattr(figures, "render", lambda job: here.append(job[3]) or real(job))
    jobs = jobs_of(tmp_path, "pprprr")
    assert render_figures(jobs, workers=2) == [j[2] for j in jobs]
    # the costliest first, each to the least loaded share; starting the helper costs as much as two run figures
    assert here == ["r2", "r4", "r5"]
    for job in jobs:  # the helper's papers are there too, each with its name
        assert png_title(job[2]) == job[3]


def ours(err: str) -> list[str]:
    """The lines render_figures wrote to stderr (the process's stderr may hold other threads' lines too)."""
    return [line for line in err.splitlines() if line.startswith("figure helper")]


def fake_python(tmp_path, monkeypatch, script: str):
    """A shell script in place of the interpreter that render_figures starts its helpers with."""
    fake = tmp_path / "python"
    fake.write_text("#!/bin/sh\n" + script)
    fake.chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(fake))
    return fake


def test_a_helper_that_fails_has_its_share_drawn_here(tmp_path, monkeypatch, capfd):
    script = "echo 'Traceback' >&2\necho 'RuntimeError: no display' >&2\necho noise\nexit 3\n"
    fake = fake_python(tmp_path, monkeypatch, script)
    here = []
    monkeypatch.setattr(figures, "render", lambda job: here.append(job[3]) or job[2])
    jobs = jobs_of(tmp_path, "rrrppp")
    assert render_figures(jobs, workers=2) == [j[2] for j in jobs]
    assert sorted(here) == ["p3", "p4", "p5", "r0", "r1", "r2"]
    out, err = capfd.readouterr()
    assert ours(err) == ["figure helper failed (RuntimeError: no display); drawing its 3 figures here"]
    assert "noise" not in out  # a helper's output goes nowhere
    fake.write_text("#!/bin/sh\nexit 1\n")
    render_figures(jobs, workers=2)
    assert ours(capfd.readouterr().err) == ["figure helper failed (no message); drawing its 3 figures here"]
    fake.write_text("#!/bin/sh\nprintf 'bad byte \\377' >&2\nexit 1\n")  # not UTF-8: replaced, not an error
    render_figures(jobs, workers=2)
    assert ours(capfd.readouterr().err) == ["figure helper failed (bad byte \ufffd); drawing its 3 figures here"]


def test_three_workers_start_two_helpers(tmp_path, monkeypatch, capfd):
    calls = []
    fake_python(tmp_path, monkeypatch, f'echo "$@" >> {tmp_path / "calls"}\nexit 0\n')
    monkeypatch.setattr(figures, "render", lambda job: calls.append(job[3]) or job[2])
    jobs = jobs_of(tmp_path, "rrrrrrrr")
    render_figures(jobs, workers=3)
    started = (tmp_path / "calls").read_text().splitlines()
    assert len(started) == 2 and all(s.startswith("-m sprayer_cosim.analysis.figures ") for s in started)
    # each helper's jobs in a pickle of its own, numbered by share, in a temporary folder named for the project
    assert sorted(re.sub(r".*/", "", s) for s in started) == ["jobs-1.pickle", "jobs-2.pickle"]  # in either order
    assert all(re.search(r"/sprayer-figures-[^/]+/jobs-\d\.pickle$", s) for s in started)
    assert calls == ["r0", "r1", "r2", "r5"]  # 4 here (cost 12), 2 in each helper (6 + 6)
    assert ours(capfd.readouterr().err) == []
    render_figures(jobs_of(tmp_path, "rrrrr"), workers=9)  # more workers than jobs: idle shares start nothing
    assert len((tmp_path / "calls").read_text().splitlines()) == 2 + 2


@pytest.mark.slow
def test_the_helpers_entry_point_draws_the_pickled_jobs(tmp_path):
    jobs = jobs_of(tmp_path, "rp")
    (tmp_path / "jobs.pickle").write_bytes(pickle.dumps(jobs))
    assert figures._main([str(tmp_path / "jobs.pickle")]) == 0
    assert [png_title(j[2]) for j in jobs] == ["r0", "p1"]
