"""The MPC in C (SprayerMPC.fmu) against the Python MPC, in one run on this machine.

    python benchmarks/mpc_c.py [--repeats 5] [--runs 40]

1. The C step alone: benchmarks/c/mpc_harness.c, compiled from fmu/c/mpc with the FMU's flags, steps the
   controller through the 100 measurements of a circle-feasible closed loop; median and p95 in us.
2. The same controller through FMPy: the Python master's call of SprayerMPC.fmu (set inputs, get outputs,
   do step: ``controller = "ltv-mpc-c"``), and the FMU's own ``solve_time`` output, over a closed loop.
3. A 10 s closed loop (circle-feasible), ``ltv-mpc-c`` against ``ltv-mpc``: the run's wall time, median over
   the repeats, interleaved.
4. Batch throughput on 2 local workers: the 40-run Monte Carlo of examples/noise-montecarlo.toml (10 s runs,
   no time series), with each controller, interleaved.

The machine is shared and noisy: compare within one run; the ratios are the figures to quote.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from sprayer_cosim.cosim.batch.run import run_batch
from sprayer_cosim.cosim.batch.sweep import load_sweep
from sprayer_cosim.cosim.sim.runner import run_scenario
from sprayer_cosim.fmu.build import CFLAGS, controller_spec
from sprayer_cosim.fmu.mpc_variables import MEASURED
from sprayer_cosim.fmu.targets import MPC_SOURCES

ROOT = Path(__file__).resolve().parent.parent
MPC_DIR = ROOT / "fmu" / "c" / "mpc"
C_DIR = MPC_DIR.parent
SWEEP = ROOT / "examples" / "noise-montecarlo.toml"


def c_harness(repeats: int, defines: tuple[str, ...] = ()) -> dict:
    """The harness's figures over circle-feasible's measurements, built with the controller's flags and ``defines``
    (``("-DMPC_IPM_ONLY",)``: the interior point alone)."""
    r = run_scenario("circle-feasible")
    ts = r.timeseries
    n_sub = int(round(r.scenario.mpc.Ts / r.scenario.sim.record_step))
    rows = ts[list(MEASURED)].to_numpy()[:-1:n_sub]
    with tempfile.TemporaryDirectory() as tmp:
        meas = Path(tmp) / "meas.txt"
        np.savetxt(meas, rows, fmt="%.17g")
        exe = Path(tmp) / "mpc_harness"
        flags = [f for f in CFLAGS if f not in ("-fPIC", "-fvisibility=hidden")] + list(controller_spec().cflags)
        flags += list(defines)
        sources = [C_DIR / f for f in MPC_SOURCES if f != "mpc/settings.c"]  # the harness sets its settings itself
        subprocess.run(
            ["gcc", *flags, f"-I{MPC_DIR}", str(ROOT / "benchmarks" / "c" / "mpc_harness.c"), *map(str, sources)]
            + ["-o", str(exe), "-lm"],
            check=True,
        )
        out = subprocess.run([str(exe), str(meas), str(20 * repeats)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def through_fmpy() -> dict:
    r = run_scenario("circle-feasible", {"controller": "ltv-mpc-c"})
    calls = r.timeseries["solve_time"].dropna().to_numpy() * 1e6
    from sprayer_cosim.cosim.sim.mpc_c import _CACHE

    fmu = next(iter(_CACHE.fmus.values()))  # the FMU the run used: its own solve time, step by step
    own = []
    fmu.initialize({})
    y = r.timeseries[list(MEASURED)].to_numpy()[::10][:100]
    for k, row in enumerate(y):
        fmu.set_inputs(list(row))
        own.append(fmu.outputs()[5] * 1e6)
        fmu.do_step(0.1 * k, 0.1)
    return {
        "call_median_us": float(np.median(calls)),
        "call_p95_us": float(np.percentile(calls, 95)),
        "fmu_solve_median_us": float(np.median(own)),
        "fmu_solve_p95_us": float(np.percentile(own, 95)),
    }


def closed_loops(repeats: int) -> dict:
    walls = {"ltv-mpc-c": [], "ltv-mpc": []}
    for name in walls:  # warm: the FMU loaded, the QP compiled
        run_scenario("circle-feasible", {"controller": name})
    for _ in range(repeats):
        for name in walls:
            t0 = time.perf_counter()
            run_scenario("circle-feasible", {"controller": name})
            walls[name].append(time.perf_counter() - t0)
    return {name: 1e3 * statistics.median(w) for name, w in walls.items()}


def batches(repeats: int, runs: int) -> dict:
    rates = {"ltv-mpc-c": [], "ltv-mpc": []}
    with tempfile.TemporaryDirectory() as tmp:
        sweeps = {}
        for name in rates:
            text = SWEEP.read_text().replace("samples = 40", f"samples = {runs}")
            text = text.replace("[montecarlo]\n", f'[set]\ncontroller = "{name}"\n\n[montecarlo]\n', 1)
            path = Path(tmp) / f"{name}.toml"
            path.write_text(text)
            sweeps[name] = load_sweep(path)
        for k in range(repeats):
            for name, sweep in sweeps.items():
                t0 = time.perf_counter()
                res = run_batch(sweep, Path(tmp) / f"out-{name}-{k}", workers=2, progress=False, timeseries=False)
                wall = time.perf_counter() - t0
                assert res.failed == 0
                rates[name].append(60 * runs / wall)
    return {name: statistics.median(r) for name, r in rates.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--runs", type=int, default=40)
    args = ap.parse_args()
    h = c_harness(args.repeats)
    print(
        f"C step alone ({h['steps']} steps): median {h['median_us']:.1f} us, p95 {h['p95_us']:.1f} us, "
        f"{h['iterations']:.1f} solver iterations a step"
    )
    f = through_fmpy()
    print(
        f"through FMPy: the master's call median {f['call_median_us']:.1f} us, p95 {f['call_p95_us']:.1f} us; "
        f"the FMU's own solve_time median {f['fmu_solve_median_us']:.1f} us, p95 {f['fmu_solve_p95_us']:.1f} us"
    )
    loops = closed_loops(args.repeats)
    print(
        f"10 s closed loop (circle-feasible), median of {args.repeats}: ltv-mpc-c {loops['ltv-mpc-c']:.1f} ms, "
        f"ltv-mpc {loops['ltv-mpc']:.1f} ms ({loops['ltv-mpc'] / loops['ltv-mpc-c']:.2f}x)"
    )
    rates = batches(max(1, args.repeats // 2), args.runs)
    print(
        f"batch, 2 local workers, {args.runs} runs of 10 s: ltv-mpc-c {rates['ltv-mpc-c']:.0f} runs/min, "
        f"ltv-mpc {rates['ltv-mpc']:.0f} runs/min ({rates['ltv-mpc-c'] / rates['ltv-mpc']:.2f}x)"
    )


if __name__ == "__main__":
    main()
