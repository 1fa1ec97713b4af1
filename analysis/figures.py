"""Figures of runs (matplotlib, PNG), readable without the code.

Every figure file is named after what it shows, by string, never with
``Path.with_suffix`` (run names contain dots: ``circle.kanayama-pi``), and
carries that name in its PNG metadata (``Title``), so a reader and a test can
tell which run a picture belongs to. Three kinds:

- :func:`run_figure`: one run, eight panels (path at equal scale, velocities
  with their bounds, pose errors, velocity errors, duties, motor currents,
  tank and disturbances (F_d, T_d), controller time with the first step apart);
- :func:`controllers_figure`: several controllers on one scenario, on the same
  axes (the report's MPC-against-baseline comparison);
- :func:`paper_figure`: the paper's Figs. 8-14 one for one (:mod:`analysis.paper_figures` holds their captions
  and what differs).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

BOUND = 1.2  # the paper's |v|, |omega| bound (section 5)
DPI = 80
_ADJUST = {"left": 0.07, "right": 0.98, "bottom": 0.05, "top": 0.93, "hspace": 0.42, "wspace": 0.3}


def figure_path(folder: Path, name: str) -> Path:
    """``folder/<name>.png``: the name is kept whole (dots included)."""
    return Path(folder) / f"{name}.png"


#: Bounds are grey, never the colour of a signal (the disturbance is C3, red).
BOUND_COLOR = "0.45"
#: v's and omega's references are dashed in step, so that equal references still show both colours.
REF_DASHES = {"v": (0, (4, 4)), "omega": (4, (4, 4))}


def _bounds(a, bound: float, label: bool = True) -> None:
    for s in (-1, 1):
        a.axhline(s * bound, color=BOUND_COLOR, lw=0.8, ls=":")
    if label:
        a.text(
            1.0,
            bound,
            f"bound {bound:g} ",
            color=BOUND_COLOR,
            va="bottom",
            ha="right",
            fontsize=7,
            transform=a.get_yaxis_transform(),
        )


def _path(a, df: pd.DataFrame, label: str = "robot (FMU)", color: str = "C0", reference: bool = True) -> None:
    if reference:
        a.plot(df["x_ref"], df["y_ref"], "k--", lw=1, label="reference")
    a.plot(df["x"], df["y"], color=color, lw=1.5, label=label)
    a.plot(df["x"].iloc[0], df["y"].iloc[0], "o", color=color, ms=4)
    a.set(xlabel="x [m]", ylabel="y [m]", title="Path in the plane (equal scale)")
    a.set_aspect("equal", adjustable="datalim")


def _velocities(a, df: pd.DataFrame, v_max: float = BOUND, omega_max: float = BOUND) -> None:
    """v and omega against their references, with their bounds (one pair of lines when the bounds are equal)."""
    t = df["time"]
    a.plot(t, df["v"], "C0", label="v [m/s]")
    a.plot(t, df["v_ref"], color="C0", ls=REF_DASHES["v"], lw=1, label="v reference")
    a.plot(t, df["omega"], "C1", label="omega [rad/s]")
    a.plot(t, df["omega_ref"], color="C1", ls=REF_DASHES["omega"], lw=1, label="omega reference")
    _bounds(a, v_max)
    if omega_max != v_max:
        _bounds(a, omega_max)
    a.set(xlabel="time [s]", ylabel="[m/s] or [rad/s]")


def run_figure(
    df: pd.DataFrame,
    name: str,
    description: str = "",
    v_max: float = BOUND,
    omega_max: float = BOUND,
    u_max: float = 1.0,
) -> plt.Figure:
    """Eight panels of one run; the figure's title names the run."""
    fig, ax = plt.subplots(4, 2, figsize=(12, 14))
    fig.subplots_adjust(**_ADJUST)
    t = df["time"]
    _path(ax[0, 0], df)
    ax[0, 0].legend(loc="best", fontsize=7)
    a = ax[0, 1]
    _velocities(a, df, v_max, omega_max)
    a.set_title("Linear and angular velocity")
    a.legend(loc="best", fontsize=7)
    a = ax[1, 0]
    for c, unit in (("e_x", "m"), ("e_y", "m"), ("e_alpha", "rad")):
        a.plot(t, df[c], label=f"{c} [{unit}]")
    a.axhline(0, color="k", lw=0.5)
    a.set(xlabel="time [s]", ylabel="reference - robot", title="Pose errors")
    a.legend(loc="best", fontsize=7)
    a = ax[1, 1]
    a.plot(t, df["e_v"], label="e_v [m/s]")
    a.plot(t, df["e_omega"], label="e_omega [rad/s]")
    a.axhline(0, color="k", lw=0.5)
    a.set(xlabel="time [s]", ylabel="reference - robot", title="Velocity errors")
    a.legend(loc="best", fontsize=7)
    a = ax[2, 0]
    a.step(t, df["u_L"], where="post", label="u_L")
    a.step(t, df["u_R"], where="post", label="u_R")
    _bounds(a, u_max, label=False)
    a.set(xlabel="time [s]", ylabel="duty [1] (voltage / U_0)", title="Motor duties and their bounds", ylim=(-1.1, 1.1))
    a.legend(loc="best", fontsize=7)
    a = ax[2, 1]
    a.plot(t, df["i_L"], label="i_L")
    a.plot(t, df["i_R"], label="i_R")
    a.set(xlabel="time [s]", ylabel="current [A]", title="Motor currents")
    a.legend(loc="best", fontsize=7)
    a = ax[3, 0]
    a.plot(t, df["m_h"], "C2")
    a.set(xlabel="time [s]", ylabel="herbicide mass [kg]", title="Tank contents and disturbance")
    drawn = [(c, unit, color) for c, unit, color in DISTURBANCES if c in df and np.any(df[c] != 0)]
    if drawn:
        b = a.twinx()
        for c, unit, color in drawn:
            b.plot(t, df[c], color=color, lw=1, label=f"{c} [{unit}]")
        b.set_ylabel("disturbance " + ", ".join(f"{c} [{unit}]" for c, unit, _ in drawn), color=drawn[0][2])
        if len(drawn) > 1:
            b.legend(loc="best", fontsize=7)
    _controller_time(ax[3, 1], df)
    fig.suptitle(f"{name}: {description}" if description else name)
    return fig


#: The disturbance inputs a run figure draws on its tank panel's second axis: column, unit, colour.
DISTURBANCES = (("F_d", "N", "C3"), ("T_d", "N m", "C4"))


def _controller_time(a, df: pd.DataFrame) -> None:
    """Controller time per step after the first; the first (which may build or warm up the controller) is a note.

    The first step can be far slower (cvxpy compiles the problem there, unless a
    cache already holds it), so it is left off the scale and its time given.
    """
    st = df.dropna(subset=["solve_time"])
    if not len(st):
        a.set(title="Controller time per control step (none recorded)")
        return
    first, rest = st.iloc[:1], st.iloc[1:]
    a.plot(rest["time"], 1e3 * rest["solve_time"], ".", ms=3)
    a.set(xlabel="time [s]", ylabel="controller time [ms]", title="Controller time per control step, after the first")
    top = 1.2e3 * float(rest["solve_time"].max()) if len(rest) else None
    if top is not None:
        a.set_ylim(0, top)
    build = 1e3 * float(first["solve_time"].iloc[0])
    where = " (above this scale)" if top is not None and build > top else ""
    a.annotate(
        f"first step: {build:.3g} ms{where}",
        xy=(0.02, 0.95),
        xycoords="axes fraction",
        va="top",
        fontsize=7,
        color="0.2",
    )


def controllers_figure(runs: Mapping[str, pd.DataFrame], scenario: str, mode: str = "tracking") -> plt.Figure:
    """Several controllers on one scenario, on the same axes (labels are the dict's keys)."""
    fig, ax = plt.subplots(2, 2, figsize=(12, 8.5))
    fig.subplots_adjust(**{**_ADJUST, "bottom": 0.07, "top": 0.91, "hspace": 0.32})
    for k, (label, df) in enumerate(runs.items()):
        c, t = f"C{k}", df["time"]  # the k-th run's colour, the same on every panel
        if mode == "velocity":
            ax[0, 0].plot(t, df["v"], color=c, label=f"v, {label}")
            ax[0, 1].plot(t, df["omega"], color=c, label=f"omega, {label}")
            ax[1, 0].plot(t, df["e_v"], color=c, label=label)
            ax[1, 1].plot(t, df["e_omega"], color=c, label=label)
            if k == 0:
                ax[0, 0].plot(t, df["v_ref"], "k--", lw=1, label="reference")
                ax[0, 1].plot(t, df["omega_ref"], "k--", lw=1, label="reference")
        else:
            _path(ax[0, 0], df, label=label, color=c, reference=k == 0)
            ax[0, 1].plot(t, np.hypot(df["e_x"], df["e_y"]), color=c, label=label)
            ax[1, 0].plot(t, df["e_alpha"], color=c, label=label)
            ax[1, 1].plot(t, np.abs(df["u_L"]) + np.abs(df["u_R"]), color=c, lw=1, label=label)
    if mode == "velocity":
        titles = [("v [m/s]", "Linear velocity"), ("omega [rad/s]", "Angular velocity")]
        titles += [("e_v [m/s]", "Linear velocity error"), ("e_omega [rad/s]", "Angular velocity error")]
        panels = list(ax.flat)
    else:  # the path panel (the first) has its labels from _path
        titles = [("|(e_x, e_y)| [m]", "Position error"), ("e_alpha [rad]", "Heading error")]
        titles += [("|u_L| + |u_R| [1]", "Effort (sum of the duty magnitudes)")]
        panels = list(ax.flat)[1:]
    for a, (ylabel, title) in zip(panels, titles, strict=True):
        a.set(xlabel="time [s]", ylabel=ylabel, title=title)
    for a in ax.flat:
        a.legend(loc="best", fontsize=7)
    fig.suptitle(f"{scenario}: {' against '.join(runs)}")
    return fig


def path_following_figure(timed: pd.DataFrame, followed: pd.DataFrame, scenario: str) -> plt.Figure:
    """One reference tracked in time and followed as a path: the paths, the distance from the path, the speed."""
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.6))
    fig.subplots_adjust(left=0.05, right=0.98, bottom=0.13, top=0.84, wspace=0.28)
    _path(ax[0], timed, label="in time", color="C0")
    _path(ax[0], followed, label="as a path", color="C1", reference=False)
    ax[0].legend(loc="best", fontsize=7)
    ax[1].plot(timed["time"], np.hypot(timed["e_x"], timed["e_y"]), "C0", label="in time: from the reference point")
    ax[1].plot(followed["time"], followed["e_lat"].abs(), "C1", label="as a path: from the path (lateral)")
    ax[1].set_yscale("log")
    ax[1].set(xlabel="time [s]", ylabel="[m]", title="Distance from the reference")
    ax[2].plot(timed["time"], timed["v"], "C0", label="in time")
    ax[2].plot(followed["time"], followed["v"], "C1", label="as a path")
    ax[2].plot(followed["time"], followed["v_ref"], "C1--", lw=1, label="governed reference")
    _bounds(ax[2], BOUND)
    ax[2].set(xlabel="time [s]", ylabel="v [m/s]", title="Ground speed")
    for a in ax[1:]:
        a.legend(loc="best", fontsize=7)
    fig.suptitle(f"{scenario}: tracked in time against followed as a path")
    return fig


def _align_zero(a, b, values: pd.Series) -> None:
    """Scale the twin axis ``b`` so that its 0 lies on ``a``'s 0 (and never on one of ``a``'s bound lines)."""
    lo, hi = a.get_ylim()
    peak = float(np.max(np.abs(values))) * 1.1
    span = max(abs(lo), abs(hi))
    b.set_ylim(lo / span * peak, hi / span * peak)


def paper_figure(number: int, runs: Mapping[str, pd.DataFrame], caption: str) -> plt.Figure:
    """The paper's Fig. ``number`` (8-14) drawn from ``runs``, the runs it shows in order (name -> time series)."""
    names = list(runs)
    fig, ax = plt.subplots(1, 2 if number == 14 else 1, figsize=(11 if number == 14 else 7, 4.8), squeeze=False)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.12, top=0.84, wspace=0.25)
    if number in (8, 13):
        df = runs[names[0]]
        a = ax[0, 0]
        _velocities(a, df)
        if number == 13 and np.any(df["F_d"] != 0):
            b = a.twinx()
            b.plot(df["time"], df["F_d"], "C3", lw=1)
            b.set_ylabel("F_d [N]", color="C3")
            b.tick_params(axis="y", colors="C3")
            _align_zero(a, b, df["F_d"])
            fig.subplots_adjust(right=0.88)  # room for the force's axis
    elif number == 9:
        df = runs[names[0]]
        a = ax[0, 0]
        a.plot(df["time"], df["e_v"], label="e_v [m/s]")
        a.plot(df["time"], df["e_omega"], label="e_omega [rad/s]")
        a.axhline(0, color="k", lw=0.5)
        a.set(xlabel="time [s]", ylabel="reference - robot")
    elif number == 10:
        df = runs[names[0]]
        a = ax[0, 0]
        for c in ("e_x", "e_y", "e_alpha"):
            a.plot(df["time"], df[c], label=c)
        a.axhline(0, color="k", lw=0.5)
        a.set(xlabel="time [s]", ylabel="[m] or [rad]")
    elif number in (11, 12):
        _path(ax[0, 0], runs[names[0]])
    elif number == 14:
        for a, name in zip(ax[0], names, strict=True):
            df = runs[name]
            for c in ("e_x", "e_y", "e_alpha"):
                a.plot(df["time"], df[c], label=c)
            a.axvline(2.0, color="C3", lw=0.8, ls=":")
            a.set(xlabel="time [s]", ylabel="[m] or [rad]", title=f"{name} (force step at 2 s)")
    else:
        raise ValueError(f"the paper's results are Figs. 8-14, got {number}")
    for a in ax.flat:
        a.legend(loc="best", fontsize=7)
        a.grid(alpha=0.3)
    fig.suptitle(f"Fig. {number} ({', '.join(names)}): {caption}", fontsize=10)
    return fig


def save(fig: plt.Figure, path: Path, title: str, description: str = "") -> Path:
    """Write ``fig`` as the PNG ``path`` with ``title`` (the run's or figure's name) in its metadata."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.partial.png")
    try:
        fig.savefig(tmp, dpi=DPI, metadata={"Title": title, "Description": description, "Software": "sprayer-cosim"})
        tmp.replace(path)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
    return path


def png_title(path: Path | bytes) -> str | None:
    """The ``Title`` text chunk of a PNG file (or its bytes): which run or figure it shows."""
    import io

    from PIL import Image

    data = path if isinstance(path, bytes) else Path(path).read_bytes()
    with Image.open(io.BytesIO(data)) as im:
        return im.text.get("Title")


def field_figure(df: pd.DataFrame, scenario: dict, name: str) -> plt.Figure:
    """A field run at a glance: the dose that landed (L/ha) over the rows, and the path driven, spray on or off."""
    from matplotlib.collections import LineCollection

    from sprayer_cosim.analysis.dose import dose_map, plan_of, target_mask

    plan = plan_of(scenario)
    spray = scenario["spray"]
    m = dose_map(df, plan, spray, scenario["parameters"]["rho"])
    rate = float(spray["rate"])
    x0, x1, y0, y1 = m.extent
    panel = min(max(11.0 * (y1 - y0) / (x1 - x0), 1.5), 6.0)  # each panel's height at the field's aspect [in]
    fig, (a, b) = plt.subplots(2, 1, figsize=(12, 2 * panel + 1.6), sharex=True, sharey=True)
    im = a.imshow(m.dose, origin="lower", extent=m.extent, cmap="viridis", vmin=0.0, vmax=1.5 * rate)
    fig.colorbar(im, ax=a, label="dose [L/ha]", fraction=0.03, pad=0.01)
    X, Y = m.centres()
    a.contour(X, Y, target_mask(plan, spray["swath"], X, Y).astype(float), levels=[0.5], colors="w", linewidths=0.8)
    a.set_title(f"{name}: the dose that landed (target {rate:g} L/ha; white: the rows' target bands)")
    a.set_ylabel("y [m]")
    t = np.linspace(0.0, plan.path.duration, 4000)
    px, py = plan.path.position(t)
    b.plot(px, py, color="0.6", linestyle="--", linewidth=0.8, label="planned path")
    on = np.asarray(df["spray_on"], bool) if "spray_on" in df else np.asarray(df["spray"]) > 0
    pts = np.column_stack([df["x"], df["y"]])
    segs = np.stack([pts[:-1], pts[1:]], axis=1)
    colors = np.where(on[:-1, None], np.array([[0.0, 0.55, 0.2, 1.0]]), np.array([[0.85, 0.2, 0.1, 1.0]]))
    b.add_collection(LineCollection(segs, colors=colors, linewidths=1.6))
    b.plot([], [], color=(0.0, 0.55, 0.2), label="driven, spraying")
    b.plot([], [], color=(0.85, 0.2, 0.1), label="driven, valve closed")
    shape = "corners rounded" if plan.turn == "corners" else f"{plan.turn} turns"
    b.set_title(f"the path driven: {shape} at radius {plan.radius:.2f} m")
    b.set_xlabel("x [m]")
    b.set_ylabel("y [m]")
    b.legend(loc="upper right", fontsize="small")
    for ax in (a, b):
        ax.set_aspect("equal")
    fig.tight_layout()
    return fig


_KINDS = {
    "field": field_figure,
    "run": run_figure,
    "controllers": controllers_figure,
    "paper": paper_figure,
    "path": path_following_figure,
}


def render(job: tuple) -> Path:
    """Draw and save one figure job ``(kind, args, path, title, description)``; kind is run, controllers or paper."""
    kind, args, path, title, description = job
    return save(_KINDS[kind](*args), path, title, description)


#: rough relative cost of drawing each kind, for sharing the jobs out
_COST = {"field": 3.0, "run": 3.0, "controllers": 2.0, "paper": 1.0, "path": 1.5}
#: what starting a helper process costs (interpreter and imports), in the same units
_START_COST = 6.0


def render_figures(jobs: list[tuple], workers: int = 1) -> list[Path]:
    """Render every job; with ``workers > 1``, helper processes share the work with this one.

    Helpers are fresh interpreters running ``python -m sprayer_cosim.analysis.figures`` on a pickle of
    their jobs: unlike a multiprocessing pool they neither fork a parent that holds threads nor
    re-import the caller's ``__main__`` script. A helper that fails is reported on stderr and its
    share is drawn here, so the report is complete either way.
    """
    if workers <= 1 or len(jobs) <= 4:
        return [render(job) for job in jobs]
    import pickle
    import subprocess
    import sys
    import tempfile

    shares: list[list[tuple]] = [[] for _ in range(workers)]
    load = [0.0] + [_START_COST] * (workers - 1)  # share 0 is this process's
    for job in sorted(jobs, key=lambda j: -_COST[j[0]]):
        k = load.index(min(load))
        shares[k].append(job)
        load[k] += _COST[job[0]]
    with tempfile.TemporaryDirectory(prefix="sprayer-figures-") as tmp:
        helpers = []
        for k, share in enumerate(shares[1:], 1):
            if not share:
                continue
            path = Path(tmp) / f"jobs-{k}.pickle"
            path.write_bytes(pickle.dumps(share))
            cmd = [sys.executable, "-m", "sprayer_cosim.analysis.figures", str(path)]
            helpers.append((share, subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)))
        for job in shares[0]:
            render(job)
        for share, proc in helpers:
            _, err = proc.communicate()
            if proc.returncode != 0:
                last = (err.decode(errors="replace").strip().splitlines() or ["no message"])[-1]
                print(f"figure helper failed ({last}); drawing its {len(share)} figures here", file=sys.stderr)
                for job in share:
                    render(job)
    return [job[2] for job in jobs]


def _main(argv: list[str]) -> int:
    """``python -m sprayer_cosim.analysis.figures JOBS.pickle``: render the pickled jobs (a report's helper)."""
    import pickle

    for job in pickle.loads(Path(argv[0]).read_bytes()):
        render(job)
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(_main(sys.argv[1:]))
