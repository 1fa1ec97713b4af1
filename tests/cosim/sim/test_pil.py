"""Processor-in-the-loop: the C controller on the host, on aarch64 Linux under qemu-aarch64 and bare on a
Cortex-M7 under qemu-system-arm, in the loop with the plant FMU; against the host C controller (SprayerMPC.fmu).

The emulators come from Debian (.ci/run installs them); under CI=true a missing one fails the test.
"""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.pil import PILController, PILError, Target, frame
from sprayer_cosim.cosim.sim.runner import run_scenario
from sprayer_cosim.fmu.targets import TARGETS, build_target, sizes

COLUMNS = ["x", "y", "alpha", "v", "omega", "u_L", "u_R"]


def _need(name: str) -> None:
    missing = TARGETS[name].missing()
    if missing:
        if os.environ.get("CI") == "true":
            pytest.fail(f"the {name} target needs {missing}; .ci/run installs them")
        pytest.skip(f"the {name} target needs {missing}")


@pytest.mark.slow
@pytest.mark.parametrize("target", ["host", "aarch64", "cortex-m7"])
@pytest.mark.parametrize(
    "name, overrides",
    [("circle-feasible", {}), ("velocity-step", {"mpc.delay_compensation": True}), ("eight", {"mpc.terminal": "lqr"})],
    ids=["circle-feasible", "velocity-step-compensated", "eight-lqr"],
)
def test_the_loop_on_the_target_equals_the_host_c_controller(target, name, overrides):
    _need(target)
    pil = run_scenario(name, {**overrides, "controller": "ltv-mpc-c", "pil.target": target})
    host = run_scenario(name, {**overrides, "controller": "ltv-mpc-c"})
    assert pil.meta["controller"] == f"LTVMPC-C@{target}" and pil.meta["pil"]["target"] == target
    # measured: 0 on the host and aarch64 (no fused multiply-add, glibc's libm), 9.7e-13 m on the Cortex-M7
    # (newlib's libm)
    np.testing.assert_allclose(pil.timeseries[COLUMNS].to_numpy(), host.timeseries[COLUMNS].to_numpy(), atol=1e-9)
    report = pil.meta["pil"]
    if target == "cortex-m7":  # counted on the target: a step is some 10^5 to 10^6 instructions
        assert 1e4 < report["instructions_median"] <= report["instructions_p95"] <= report["instructions_max"] < 1e8
        assert 1e3 < report["stack_high_water_bytes"] < 64 * 1024  # within the linker script's 64 KB stack
        assert report["step_seconds_median"] is None  # no clock on the bare target
    else:
        assert report["instructions_median"] is None
    if target == "host":  # its clock: the step, and its QP alone (timed again on a copy)
        assert 0 < report["step_seconds_median"] <= report["step_seconds_p95"] < 0.05
        assert 0 < report["qp_seconds_median"] < 0.05
    assert report["interior_point_handovers"] == 0  # the active set answered every QP of these loops


def test_the_cortex_m7_counts_instructions_exactly():
    """SysTick under qemu's -icount: a loop of exactly 2 n instructions counts 2 n, to the tick's 40."""
    _need("cortex-m7")
    sc = load_scenario("circle-feasible")
    ctl = PILController(sc.mpc, sc.model, sc.mode, sc.reference, "cortex-m7")
    try:
        assert ctl.calibrate(1_000_000) == 2_000_000
        assert abs(ctl.calibrate(12_345) - 24_690) <= 40
    finally:
        ctl.close()


def test_the_bare_target_has_no_heap_and_its_sizes_are_measured():
    _need("cortex-m7")
    program = build_target("cortex-m7")
    symbols = subprocess.run(["arm-none-eabi-nm", str(program)], capture_output=True, text=True, check=True).stdout
    for name in ("malloc", "_sbrk", "free", "printf"):
        assert f" {name}\n" not in symbols and f" _{name}_r\n" not in symbols, name
    got = sizes("cortex-m7", program)
    assert 10_000 < got["text"] < 200_000 and got["bss"] > 64 * 1024  # the workspace and the painted stack
    assert 0 < got["largest_frame"] < 64 * 1024


# -- the stream: frames, hangs, deaths and bad answers ------------------------------------------------------------
def test_a_target_that_hangs_times_out_in_one_line():
    t = Target("fake", ["sleep", "30"], timeout=0.3)
    with pytest.raises(PILError, match=r"^the fake target did not answer the settings within pil.timeout = 0.3 s"):
        t.ask(b"I", [1.0], "the settings")


def test_a_target_that_dies_says_so():
    t = Target("fake", [sys.executable, "-c", "import sys; sys.stderr.write('boom\\n')"], timeout=5)
    with pytest.raises(PILError, match="stopped .*boom"):
        t.ask(b"I", [1.0], "the settings")


def test_an_answer_with_a_bad_crc_is_refused():
    bad = frame(b"A", [1.0, 2.0])[:-1] + b"\x00"
    code = f"import sys; sys.stdin.buffer.read(1); sys.stdout.buffer.write({bad!r}); sys.stdout.flush()"
    t = Target("fake", [sys.executable, "-c", code], timeout=5)
    with pytest.raises(PILError, match="fails its CRC"):
        t.ask(b"I", [1.0], "the settings")


def test_the_target_refuses_a_corrupted_frame_and_a_step_before_its_settings():
    _need("host")
    program = build_target("host")
    good = frame(b"S", [0.0] * 11)
    corrupted = good[:-1] + bytes([good[-1] ^ 0xFF])
    proc = subprocess.run([str(program)], input=corrupted + good, capture_output=True, timeout=10)
    answers = proc.stdout
    assert answers[:3] == b"PLE" and answers.count(b"PLE") == 2  # a refusal each: the bad CRC, then no settings
    (n,) = np.frombuffer(answers[3:5], "<u2")
    said = np.frombuffer(answers[5 : 5 + 8 * int(n)], "<f8")
    assert said[0] == 1 and bytes(int(c) for c in said[1:]).decode() == "a bad frame (its marker, count or CRC)"


def test_pil_is_refused_where_it_cannot_run():
    from sprayer_cosim.cosim.errors import ScenarioError

    with pytest.raises(ScenarioError, match="pil.target = 'host' runs the C controller on its processor"):
        load_scenario("circle-feasible", {"pil.target": "host"})  # the Python MPC
    with pytest.raises(ScenarioError, match="zero-delay"):
        load_scenario(
            "circle-feasible", {"controller": "ltv-mpc-c", "pil.target": "host", "sim.exchange": "one-step-late"}
        )


def test_a_missing_cross_compiler_is_named():
    from sprayer_cosim.fmu.spec import BuildError

    if shutil.which("aarch64-linux-gnu-gcc"):
        path = os.environ["PATH"]
        os.environ["PATH"] = "/nonexistent"
        try:
            with pytest.raises(BuildError, match="the aarch64 target needs aarch64-linux-gnu-gcc, qemu-aarch64"):
                build_target("aarch64")
        finally:
            os.environ["PATH"] = path


def test_the_solver_stays_under_its_cap_over_a_sampled_region():
    """The certificate (cosim/sim/certificate.py) on circle-feasible: 500 samples, each solved well under the cap
    (benchmarks/certificate.py runs 10 000 per scenario)."""
    from sprayer_cosim.cosim.sim.certificate import certify, iteration_cap, sample_region

    _need("host")
    sc = load_scenario("circle-feasible")
    got = certify(sc, 500, seed=3)
    assert got["cap"] == iteration_cap() == 60 and got["active_set_cap"] == iteration_cap("AS_MAX_ITER", "qpas.c") == 50
    assert got["at_cap"] == 0 and got["solved"] == 500 and 5 <= got["iterations_median"] <= got["iterations_max"] < 30
    assert got["handed_over"] == 0 and got["active_set_iterations_max"] == got["iterations_max"]
    region = sample_region(sc, 200, seed=3)  # the region is what it says: off the reference, beyond the bounds
    assert max(abs(m["v"]) for m in region) > 1.2 and max(m["m_h"] for m in region) <= sc.parameters.m_h0


@pytest.mark.slow
@pytest.mark.parametrize("target", ["host-float", "cortex-m4f"])
@pytest.mark.parametrize("name", ["circle-feasible", "velocity-step", "eight"])
def test_the_single_precision_build_closes_the_loop_near_the_double_one(target, name):
    """What single precision costs (docs/embedded.md): measured on host-float, positions within 3.3e-6 m
    (circle-feasible), 1.3e-5 m (velocity-step) and 2.5e-6 m (the eight, whose duties ride their bounds: it
    failed 7 of 100 solves with the interior point) of the double controller's loop, duties within 1.1e-5,
    2.3e-5 and 5.3e-5, no failed solve."""
    _need(target)
    single = run_scenario(name, {"controller": "ltv-mpc-c", "pil.target": target})
    double = run_scenario(name, {"controller": "ltv-mpc-c"})
    assert single.meta["solver_failures"] == 0
    pos = ["x", "y"]
    np.testing.assert_allclose(single.timeseries[pos].to_numpy(), double.timeseries[pos].to_numpy(), atol=1e-4)
    duties = ["u_L", "u_R"]
    np.testing.assert_allclose(single.timeseries[duties].to_numpy(), double.timeseries[duties].to_numpy(), atol=5e-4)
    assert np.abs(single.timeseries[duties].to_numpy() - double.timeseries[duties].to_numpy()).max() > 1e-6  # float
    _need("host")
    host = run_scenario(name, {"controller": "ltv-mpc-c", "pil.target": "host", "duration": 0.3})
    assert single.meta["pil"]["workspace_bytes"] < 0.6 * host.meta["pil"]["workspace_bytes"]  # its workspace in floats


#: a QP structure the C controller supports: its horizons and bounds (cosim.sim.mpc_c._qp_structure)
STRUCTURES = st.fixed_dictionaries(
    {
        "mpc.P": st.integers(3, 14),
        "mpc.m": st.integers(1, 6),
        "mpc.v_max": st.sampled_from([0.4, 0.6, 1.0]),
        "mpc.omega_max": st.sampled_from([1.0, 2.0]),
        "mpc.u_max": st.sampled_from([0.8, 1.0]),
        "mpc.du_max": st.sampled_from([0.0, 0.1]),
        "mpc.du_bound": st.sampled_from(["soft", "hard"]),
        "mpc.i_max": st.sampled_from([0.0, 4.0]),
    }
).map(lambda s: {**s, "mpc.m": min(s["mpc.m"], s["mpc.P"])})


@pytest.mark.slow
@settings(max_examples=3, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(structure=STRUCTURES)
def test_pil_runs_any_structure_the_c_controller_supports_and_equals_the_host(structure):
    """A QP generated for the structure (not the committed P = 10, m = 5) on every target: the same loop as the
    host's SprayerMPC.fmu built for it. Before the generated header was found first, every target refused."""
    for target in ("host", "aarch64", "cortex-m7"):
        _need(target)
    settings_ = {**structure, "controller": "ltv-mpc-c", "duration": 1.5}
    host = run_scenario("circle-feasible", settings_)
    for target in ("host", "aarch64", "cortex-m7"):
        pil = run_scenario("circle-feasible", {**settings_, "pil.target": target})
        np.testing.assert_allclose(pil.timeseries[COLUMNS].to_numpy(), host.timeseries[COLUMNS].to_numpy(), atol=1e-9)


def test_a_bare_targets_refusal_says_its_values_as_the_hosts_does(monkeypatch):
    """The Cortex-M has no heap for snprintf of a double: mpc.c formats its values itself, the same text."""
    from sprayer_cosim.cosim.sim import pil as pil_module

    said = {}
    for target in ("host", "cortex-m7"):
        _need(target)
        monkeypatch.setattr(pil_module, "target_program", lambda config, t: build_target(t))  # the committed QP
        for name, value in (("mpc.P", 8), ("mpc.v_max", 0.75)):
            scenario = load_scenario("circle-feasible", {"controller": "ltv-mpc-c", name: value})
            with pytest.raises(PILError) as refused:
                PILController(scenario.mpc, scenario.model, scenario.mode, scenario.reference, target)
            said[target, name] = str(refused.value).split("refused the settings: ")[1]
    assert said["host", "mpc.P"] == said["cortex-m7", "mpc.P"]
    assert "generated for P = 10, m = 5, not P = 8, m = 5" in said["cortex-m7", "mpc.P"]
    assert said["host", "mpc.v_max"] == said["cortex-m7", "mpc.v_max"] and "%" not in said["cortex-m7", "mpc.v_max"]


def test_the_cost_per_iteration_leaves_out_steps_that_took_none():
    """A step its starting set answered (0 iterations) has no cost per iteration; before, it counted as one."""
    from sprayer_cosim.cosim.config.tables import MPCConfig

    ctl = object.__new__(PILController)
    ctl.config, ctl.program, ctl.workspace_bytes, ctl.stack, ctl.handovers = MPCConfig(), "p", 0, -1.0, 0
    ctl.target, ctl.seconds, ctl.qp_seconds = Target("cortex-m7", ["true"], 1), [], []
    ctl.instructions, ctl.iterations = [100.0, 100.0, 1000.0, 3000.0], [0, 0, 2, 3]
    report = ctl.report()
    assert report["instructions_per_iteration_median"] == 750.0 and report["iterations_max"] == 3
    ctl.iterations = [0, 0, 0, 0]
    assert ctl.report()["instructions_per_iteration_median"] is None
    ctl.target.close()
