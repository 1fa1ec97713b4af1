"""Each run's settings as its own ``run.json`` records them, and which values are assumptions.

A value is *assumed* only where no scenario set it (it is not among the
run's ``scenario.set_keys``) and the paper does not give it. A user's own
``m_b = 45`` is theirs, not an assumption; the default ``W = (10, 10, 10)``
that nobody set is.
"""

from __future__ import annotations

import pandas as pd

BASELINE = "kanayama-pi"


def _set_keys(meta: dict) -> set[str]:
    return set(meta.get("scenario", {}).get("set_keys", []))


#: how run.json names the MPCs whose horizons and weights the scenario's [mpc] sets (the Python MPC, the C MPC,
#: either delay-compensated or on a processor, and the peers'): any other controller is the baseline or one's own
MPC_NAMES = ("LTVMPC", "do-mpc", "python-control")


def _is_mpc(meta: dict) -> bool:
    controller = meta.get("controller")
    return not controller or str(controller).startswith(MPC_NAMES)  # a record that names none: as it ran, an MPC


def _numbers(values) -> str:
    return ", ".join(f"{float(v):g}" for v in values)


def _reference(spec: dict) -> str:
    rest = ", ".join(f"{k} = {v}" for k, v in spec.items() if k != "type")
    return f"{spec.get('type', '?')} ({rest})" if rest else str(spec.get("type", "?"))


def _weight(meta: dict, key: str) -> str:
    """A weight vector as the run used it, marked assumed where the run did not set it."""
    if not _is_mpc(meta):
        return "not used"
    text = _numbers(meta.get("scenario", {}).get("mpc", {}).get(key, []))
    return text if f"mpc.{key}" in _set_keys(meta) else f"{text} (assumed)"


def _qp_solver(meta: dict) -> str:
    """The QP solver the run's MPC used: the Python MPC's ``mpc.solver``, the C controller's own, or none."""
    controller = meta.get("controller", "?")
    if controller == "LTVMPC":
        return meta.get("scenario", {}).get("mpc", {}).get("solver", "clarabel")
    if controller == "LTVMPC-C":
        return "C: dual active set"
    return "not used" if controller == BASELINE else "its own"


def settings_table(metas: dict[str, dict]) -> pd.DataFrame:
    """One row per run: controller, reference, horizons, weights, bounds, and the parameters the run set."""
    rows = []
    for name, meta in metas.items():
        sc = meta.get("scenario", {})
        mpc, keys = sc.get("mpc", {}), _set_keys(meta)

        params = sc.get("parameters", {})
        own = [k.split(".", 1)[1] for k in sorted(keys) if k.startswith("parameters.")]
        rows.append(
            {
                "run": name,
                "controller": meta.get("controller", "?"),
                "mode": sc.get("mode", "?"),
                "duration [s]": sc.get("duration", float("nan")),
                "reference": _reference(sc.get("reference", {})),
                "P": mpc.get("P", "") if _is_mpc(meta) else "not used",
                "m": mpc.get("m", "") if _is_mpc(meta) else "not used",
                "Ts [s]": mpc.get("Ts", float("nan")),
                "W (x, y, alpha)": _weight(meta, "W"),
                "L (u_L, u_R)": _weight(meta, "L"),
                "bounds |v|, |omega|, |u|": _numbers(
                    [mpc.get(k, float("nan")) for k in ("v_max", "omega_max", "u_max")]
                ),
                "terminal": mpc.get("terminal", "") if _is_mpc(meta) else "not used",
                "QP solver": _qp_solver(meta),
                "parameters the run set": ", ".join(f"{k} = {params.get(k):g}" for k in own) or "none",
                "controller's model": ", ".join(f"{k} = {v:g}" for k, v in sc.get("model", {}).items())
                or "the plant's parameters",
            }
        )
    return pd.DataFrame(rows)


def weights_note(metas: dict[str, dict]) -> str:
    """Which runs use the assumed default weights, which set their own, and whether the baseline's gains show."""
    assumed = [n for n, m in metas.items() if _is_mpc(m) and "mpc.W" not in _set_keys(m)]
    own = [n for n, m in metas.items() if _is_mpc(m) and "mpc.W" in _set_keys(m)]
    parts = []
    if assumed:
        mpc = metas[assumed[0]].get("scenario", {}).get("mpc", {})
        parts.append(
            f"The MPC weights W = diag({_numbers(mpc.get('W', []))}) and L = diag({_numbers(mpc.get('L', []))}) "
            f"of {_names(assumed)} are **assumed**: the paper gives none, and the run did not set them."
        )
    if own:
        verb = "sets its" if len(own) == 1 else "set their"
        parts.append(f"{_names(own).capitalize()} {verb} own weights (below).")
    if any(m.get("controller") == BASELINE for m in metas.values()):
        parts.append("The baseline's gains are **assumed** (benchmarks/tune_baseline.py chose them).")
    return " ".join(parts) or "No run uses an MPC."


def _names(runs: list[str]) -> str:
    if len(runs) == 1:
        return f"run {runs[0]}"
    if len(runs) <= 4:
        return "runs " + ", ".join(runs)
    return f"{len(runs)} runs"


def assumptions_table(metas: dict[str, dict]) -> pd.DataFrame:
    """Every parameter: value, unit, and its source over the runs ("assumed" only where no run set it)."""
    by_name: dict[str, list[tuple[str, dict]]] = {}
    for run, meta in metas.items():
        for row in meta.get("parameter_table", []):
            by_name.setdefault(row["name"], []).append((run, row))
    rows = []
    for name, entries in by_name.items():
        first = entries[0][1]
        set_by = [run for run, r in entries if r["source"] == "set by the scenario"]
        default_runs = [(run, r) for run, r in entries if r["source"] != "set by the scenario"]
        values = sorted({float(r["value"]) for _, r in entries})
        value = f"{values[0]:g}" if len(values) == 1 else f"{values[0]:g} to {values[-1]:g} (by run; see Settings)"
        if not set_by:
            source, note = first["source"], first.get("note", "")
        elif not default_runs:
            source, note = f"set by the scenario ({_names(set_by)})", ""
        else:
            origin = default_runs[0][1]["source"]
            source = f"{origin} in {_names([r for r, _ in default_runs])}; set by the scenario in {_names(set_by)}"
            note = default_runs[0][1].get("note", "")
        rows.append({"name": name, "value": value, "unit": first.get("unit", ""), "source": source, "note": note})
    return pd.DataFrame(rows, columns=["name", "value", "unit", "source", "note"])
