"""The ``cosim`` command line: thin handlers over the library functions."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sprayer_cosim.cosim.errors import INPUT_ERRORS, CosimError, did_you_mean, numerical_warnings
from sprayer_cosim.fmu.build import BuildError

EXAMPLES = {
    "run": "cosim run circle-feasible --out results --set duration=5 --set mpc.P=12",
    "reproduce": "cosim reproduce --out results",
    "scenarios": "cosim scenarios",
    "show": "cosim show circle --set reference.radius=2 > my-circle.toml",
    "verify": "cosim verify --json",
    "build-fmu": "cosim build-fmu --out dist --fmi 3\n  cosim build-fmu --controller --scenario velocity-step",
    "report": "cosim report results",
    "batch": "cosim batch sweep.toml --workers 2 --out batch/mass",
    "review": "cosim review circle-feasible --set estimator.type=ekf",
    "export-ssp": "cosim export-ssp circle-feasible --out exchange\n  cosim export-ssp eight --plant-only --out ex\n"
    "  cosim export-ssp eight --order gauss-seidel --container --out ex",
    "export-crosscheck": "cosim export-crosscheck exchange/cross-check",
    "build-controller": "cosim build-controller --target cortex-m7 --scenario velocity-step --out targets",
}


SCENARIO_HELP = (
    "a built-in scenario's name (`cosim scenarios`), or a TOML file's path: one that holds a / or ends in .toml "
    "(./circle is a local file)"
)
FORCE_HELP = "replace a result folder that holds a different run (without it, such a folder is refused)"


class CLIError(Exception):
    """Bad command-line input: one line, exit status 2."""


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("sprayer-cosim")
    except PackageNotFoundError:
        return "0+unknown"


def _cmd_verify(args: argparse.Namespace) -> int:
    import math

    from sprayer_cosim.models.verify import format_table, standard_checks

    if not (math.isfinite(args.ts) and args.ts > 0):
        raise CLIError(f"--ts must be a positive, finite sample time [s], got {args.ts}")
    checks = standard_checks(Ts=args.ts)
    if args.json:
        print(json.dumps([c.as_dict() for c in checks], indent=2))
    else:
        print(format_table(checks))
    return 0


def _cmd_build_fmu(args: argparse.Namespace) -> int:
    from sprayer_cosim.fmu.build import build_fmu

    if args.scenario and not args.controller:
        raise CLIError("--scenario sets the controller's QP and start values; add --controller")
    if not args.controller:
        print(build_fmu(args.out, fmi_version=args.fmi))
        return 0
    from sprayer_cosim.cosim.config.scenario import load_scenario

    sc = load_scenario(args.scenario or "circle-feasible")  # checked before the controller's code is imported
    from sprayer_cosim.cosim.config.c_support import c_unsupported
    from sprayer_cosim.cosim.sim.exchange import measured_start
    from sprayer_cosim.cosim.sim.mpc_c import controller_fmu, controller_parameters

    why = c_unsupported(sc.mpc, sc.mode)
    if why:
        raise CLIError(f"--controller: SprayerMPC.fmu does not support {why}")
    params = controller_parameters(sc.mpc, sc.model, sc.mode, sc.reference)
    starts = params | measured_start(sc, args.fmi) if args.scenario else None  # its inputs at the plant's start
    print(controller_fmu(sc.mpc, args.fmi, out=args.out, starts=starts))
    return 0


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from sprayer_cosim.cosim.config.catalog import builtin_raw, builtin_scenarios  # standard library only: starts fast

    for name in builtin_scenarios():
        raw = builtin_raw(name)
        if "duration" in raw or "field" not in raw:
            duration = f"{raw.get('duration', 10.0):>7g} s"
        else:  # a field runs as long as its path takes (planned on loading: `cosim show NAME` gives it)
            duration = "its path"
        print(f"{name:<18} {duration}  {raw.get('description', '')}")
    return 0


def _parse_sets(pairs: list[str]) -> dict[str, str]:
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise CLIError(f"--set expects key=value, got {pair!r}")
        out[key.strip()] = value.strip()
    return out


def _overrides(args: argparse.Namespace) -> dict:
    """The ``--set key=value`` pairs of a command, each value read as TOML."""
    from sprayer_cosim.cosim.config.scenario import parse_set_value

    return {k: parse_set_value(v) for k, v in _parse_sets(args.set).items()}


def _cmd_run(args: argparse.Namespace) -> int:
    from sprayer_cosim.cosim.config.scenario import load_scenario

    scenario = load_scenario(args.scenario, _overrides(args))  # validated before anything runs (or is imported)
    from sprayer_cosim.cosim.batch.progress import Progress
    from sprayer_cosim.cosim.config.identity import run_identity
    from sprayer_cosim.cosim.sim.results import check_target, write_run
    from sprayer_cosim.cosim.sim.runner import simulate
    from sprayer_cosim.fmu import instantiation_token

    check_target(Path(args.out), scenario.name, run_identity(scenario.as_dict(), instantiation_token()), args.force)
    from sprayer_cosim.cosim.sim.review import plausibility_warnings

    for line in plausibility_warnings(scenario):  # it runs, as asked; but say what is likely a mistake
        print(f"cosim run: warning: {line}", file=sys.stderr)
    # a bar of simulated time on a terminal only (a log gets the one result line below)
    bar = Progress(scenario.n_steps, scenario.name, terminal_only=True)
    ts = scenario.mpc.Ts
    try:
        result = simulate(
            scenario, on_step=(lambda k: bar.update("", f"t = {(k + 1) * ts:.1f} s")) if bar.live else None
        )
    finally:
        bar.close()
    out = write_run(result, Path(args.out), force=args.force)
    from sprayer_cosim.cosim.sim.outcome import failure_line, summary_line

    print(f"{summary_line(result)} -> {out}")
    outcome = result.meta["mission"]
    if not outcome["ok"]:  # the run ended, its results are written, but its job was not done
        print(f"cosim run: {failure_line(scenario.name, outcome)}", file=sys.stderr)
        return 1
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    from sprayer_cosim.cosim.config.scenario import load_scenario
    from sprayer_cosim.cosim.config.schema import show

    print(show(load_scenario(args.scenario, _overrides(args))), end="")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from sprayer_cosim.cosim.batch.reproduce import reproduce

    paths = reproduce(Path(args.out), force=args.force, workers=args.workers)
    print(paths["html"])
    return 0


def _cmd_batch(args: argparse.Namespace) -> int:
    from sprayer_cosim.cosim.batch.run import run_batch
    from sprayer_cosim.cosim.batch.sweep import load_sweep

    sweep = load_sweep(args.sweep)  # the whole design is checked before anything runs
    out = Path(args.out) if args.out else Path("batch") / sweep.name
    if args.workers < 1:
        raise CLIError(f"--workers must be >= 1, got {args.workers}")
    res = run_batch(
        sweep,
        out,
        workers=args.workers,
        scheduler=args.scheduler,
        timeseries=not args.no_timeseries,
        retries=args.retries,
        retry_failed=args.retry_failed,
    )
    where = f"Dask at {args.scheduler}" if args.scheduler else f"{args.workers} local worker(s)"
    kept = f", {res.kept_failed} failed rows kept (--retry-failed re-runs them)" if res.kept_failed else ""
    print(
        f"{sweep.name}: {len(sweep.samples)} runs ({res.skipped} resumed, {res.done} run now on {where}), "
        f"{res.failed} failed{kept}, {res.wall_time_s:.1f} s -> {out / 'runs.parquet'}"
    )
    if res.failed:
        for _, row in res.table[res.table.status != "ok"].head(5).iterrows():
            print(f"  run {row['index']} failed: {row['error']}", file=sys.stderr)
    missed = res.missed_missions
    if len(missed):
        first = missed.iloc[0]
        print(
            f"  {len(missed)} run(s) failed their mission (runs {', '.join(str(i) for i in missed['index'].head(5))}"
            f"{'...' if len(missed) > 5 else ''}); run {first['index']}: {first['mission']}",
            file=sys.stderr,
        )
    return 1 if res.failed or len(missed) else 0


def _cmd_review(args: argparse.Namespace) -> int:
    from sprayer_cosim.cosim.config.scenario import load_scenario

    scenario = load_scenario(args.scenario, _overrides(args))
    from sprayer_cosim.cosim.sim.review import FAIL, format_checks, review, to_json

    checks = review(scenario)
    print(to_json(checks) if args.json else format_checks(checks))
    return 1 if any(c.status == FAIL for c in checks) else 0


def _cmd_export_ssp(args: argparse.Namespace) -> int:
    from sprayer_cosim.cosim.config.scenario import load_scenario

    sc = load_scenario(args.scenario, _overrides(args))  # validated before anything is written
    from sprayer_cosim.cosim.sim.exchange import export_ssp

    compensation = False if args.no_delay_compensation else None  # None: on, unless the scenario sets it
    path, notes = export_ssp(sc, Path(args.out), args.fmi, args.plant_only, compensation, order=args.order)
    if args.container:
        from sprayer_cosim.cosim.sim.container import export_container

        container, more = export_container(path, Path(args.out))
        print(container)
        notes += more
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    print(path)
    return 0


def _cmd_build_controller(args: argparse.Namespace) -> int:
    import json
    import shutil

    from sprayer_cosim.cosim.config.scenario import load_scenario

    sc = load_scenario(args.scenario)  # checked before anything is built
    from sprayer_cosim.cosim.sim.pil import target_program
    from sprayer_cosim.fmu.targets import sizes

    program = target_program(sc.mpc, args.target)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copy2(program, out / f"sprayer-mpc-{args.target}.elf")
    figures = {"target": args.target, "scenario": sc.name, **sizes(args.target, program)}
    (out / f"sprayer-mpc-{args.target}.json").write_text(json.dumps(figures, indent=2) + "\n")
    print(json.dumps(figures))
    return 0


def _cmd_export_crosscheck(args: argparse.Namespace) -> int:
    from sprayer_cosim.cosim.sim.exchange import export_crosscheck

    for folder in export_crosscheck(Path(args.directory)):
        print(folder)
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from sprayer_cosim.analysis.report import ReportError, build_report

    directory = Path(args.directory)
    if directory.exists() and not directory.is_dir():
        raise CLIError(f"{directory} is a file; cosim report takes the folder that cosim run, reproduce or batch wrote")
    if not directory.is_dir():
        raise CLIError(f"results directory {directory} does not exist")
    try:
        paths = build_report(directory)
    except ReportError as exc:
        raise CLIError(str(exc)) from None
    print(paths["html"])
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse, with a "did you mean" for a mistyped command."""

    def error(self, message: str):
        import re

        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:
            from sprayer_cosim.cosim.config.catalog import builtin_scenarios

            word, choices = m.group(1), re.findall(r"'([^']*)'", m.group(2))
            # a close command, else a scenario's name where the command goes (`cosim circl`)
            hint = did_you_mean(word, choices) or did_you_mean(
                word, builtin_scenarios(), show=lambda c: f"'cosim run {c}'"
            )
            if hint:
                message = f"unknown command {word!r}{hint}"
        super().error(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="cosim",
        description="Co-simulation of the MPC-controlled pesticide-spraying robot (SprayerRobot.fmu + LTV MPC).",
        epilog="examples:\n" + "\n".join(f"  {e}" for e in EXAMPLES.values()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name: str, help_: str, handler, scenario: bool = False, sets: str = "") -> argparse.ArgumentParser:
        """A command; with ``scenario`` its scenario argument and --set (its help ending in ``sets``)."""
        p = sub.add_parser(name, help=help_, description=help_, epilog=f"example:\n  {EXAMPLES[name]}")
        p.formatter_class = argparse.RawDescriptionHelpFormatter
        p.set_defaults(handler=handler)
        if scenario:
            p.add_argument("scenario", help=SCENARIO_HELP)
            p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a setting" + sets)
        return p

    run = "run one scenario (built-in name or TOML file) and write its results"
    p = add("run", run, _cmd_run, scenario=True, sets=", e.g. duration=5, mpc.P=12, parameters.m_b=35")
    p.add_argument("--out", default="results", help="output directory (default: results)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)

    p = add("reproduce", "run every paper scenario plus circle-feasible; write tables and the report", _cmd_reproduce)
    p.add_argument("--out", default="results", help="output directory (default: results)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument("--workers", type=int, default=1, help="local worker processes, as cosim batch's (default 1)")

    add("scenarios", "list the built-in scenarios", _cmd_scenarios)

    show = "print a scenario, resolved, as a TOML file to copy and edit (docs/scenarios.md: every key)"
    add("show", show, _cmd_show, scenario=True)

    p = add("verify", "python-control checks: ranks, minimal realisation, poles, DC gain", _cmd_verify)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--ts", type=float, default=0.1, help="sample time of the discrete models [s] (default 0.1)")

    p = add("build-fmu", "rebuild SprayerRobot.fmu (or SprayerMPC.fmu) from its C source", _cmd_build_fmu)
    p.add_argument("--out", default=".", help="output directory (default: .)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version, 2 or 3 (default 2)")
    p.add_argument("--controller", action="store_true", help="build SprayerMPC.fmu, the MPC in C")
    p.add_argument(
        "--scenario",
        help="with --controller: the QP of this scenario's [mpc] (generated from cvxpy) and its values as start values",
    )

    p = add("report", "rebuild the report from saved results without re-running", _cmd_report)
    p.add_argument("directory", help="a directory written by `cosim reproduce` or `cosim batch`")

    p = add("review", "check a controller design before running it (pass / warn / fail per check)", _cmd_review, True)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")

    p = add(
        "export-ssp",
        "write SCENARIO.ssp: the closed loop (plant, MPC and the scenario's input signals as FMUs, each starting "
        "as the scenario does, with its parameter set) in SSP 1.0",
        _cmd_export_ssp,
        scenario=True,
    )
    p.add_argument("--out", default=".", help="output directory (default: .)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of the FMUs inside (default 2)")
    p.add_argument("--plant-only", action="store_true", help="the plant alone, its outputs as the system's")
    p.add_argument(
        "--order",
        choices=("jacobi", "gauss-seidel"),
        default="jacobi",
        help="the engine's exchange order (default jacobi: libcosim, Ecos, FMPy; gauss-seidel: one FMU after the "
        "other, the controller first, without delay compensation)",
    )
    p.add_argument("--container", action="store_true", help="also the loop as one FMU (fmu-manipulation-toolbox)")
    p.add_argument(
        "--no-delay-compensation",
        action="store_true",
        help="the controller without delay compensation (its duties then act a step late in libcosim and Ecos); "
        "by default it is on unless the scenario sets mpc.delay_compensation",
    )

    p = add(
        "build-controller",
        "build the C controller for a processor (the PIL program: docs/embedded.md) and print its sizes",
        _cmd_build_controller,
    )
    p.add_argument(
        "--target",
        required=True,
        choices=("host", "host-float", "aarch64", "cortex-m7", "cortex-m4f"),
        help="the processor",
    )
    p.add_argument("--scenario", default="circle-feasible", help="the scenario whose QP it carries")
    p.add_argument("--out", default=".", help="output directory (default: .)")

    p = add(
        "export-crosscheck",
        "write the plant, SprayerRobot.fmu, in both FMI versions (2.0 and 3.0) in the FMI Cross-Check layout, "
        "with inputs and oracle reference results",
        _cmd_export_crosscheck,
    )
    p.add_argument("directory", help="the repository root to write fmus/<version>/cs/... into")

    p = add(
        "batch",
        "run a parameter grid or Monte Carlo design, locally or on a Dask cluster "
        "(exit 0: all ran; 1: some runs failed, each has its row; 2: bad input or an unusable output; "
        "130: interrupted)",
        _cmd_batch,
    )
    p.add_argument("sweep", help="a sweep file (TOML): base scenario, [set], then [grid] or [montecarlo]")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask distributed scheduler, e.g. tcp://host:8786")
    p.add_argument("--out", help="output directory (default: batch/<sweep name>); re-running resumes")
    p.add_argument("--no-timeseries", action="store_true", help="keep only the table, not runs/<index>/")
    p.add_argument("--retries", type=int, default=1, help="tries again for a run whose local worker died (default 1)")
    p.add_argument("--retry-failed", action="store_true", help="on resume, run the failed rows again")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if getattr(args, "out", None) is not None and not str(args.out).strip():  # it would write into the cwd
            raise CLIError(f"--out must name a folder, got {args.out!r} (for the current folder, write .)")
        with numerical_warnings(f"cosim {args.command}"):
            return args.handler(args)
    except (CLIError, *INPUT_ERRORS) as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"cosim {args.command}: error: file not found: {exc.filename}", file=sys.stderr)
        return 2
    except (CosimError, BuildError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"cosim {args.command}: failed: {first}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"cosim {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`cosim review ... | head`): stop quietly, as cat does
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
