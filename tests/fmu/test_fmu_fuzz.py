"""SprayerRobot.fmu and SprayerMPC.fmu under random call sequences (hypothesis' stateful testing), FMI 2.0 and 3.0.

Each sequence mixes re-initialisation with random parameters, inputs in and out of range (and non-finite ones),
steps of random sizes, snapshots, restores and serialized round trips. Whatever the FMU does, it must not crash
the process, must refuse what it refuses with an FMUError, keep its outputs finite, and give back exactly the
outputs of a snapshot when that snapshot is restored (directly or through its serialized bytes).
"""

import math

import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

from sprayer_cosim.cosim.errors import FMUError
from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant

pytestmark = pytest.mark.c

OUTPUTS = ["x", "y", "alpha", "v", "omega", "i_L", "i_R", "omega_L", "omega_R", "m_h"]
PARAMETER_RANGES = {"m_b": (5.0, 80.0), "R_a": (0.5, 5.0), "alpha0": (-3.0, 3.0), "x0": (-5.0, 5.0), "U_0": (6, 48)}
EXAMPLES = 60  # sequences per FMI version, each of up to 50 rules (both versions together run in about 7 s)


def machine(version: int, counts: dict):
    class FMUSequences(RuleBasedStateMachine):
        def __init__(self):
            super().__init__()
            counts["sequences"] = counts.get("sequences", 0) + 1
            self.plant = FMUPlant(fmi_version=version)
            self.snapshots: list[tuple] = []
            self.ok = False  # initialised and not failed since
            self.t = 0.0

        def teardown(self):
            for state, _ in self.snapshots:
                self.plant.free_state(state)
            self.plant.close()

        @initialize(params=st.dictionaries(st.sampled_from(sorted(PARAMETER_RANGES)), st.floats(0, 1), max_size=3))
        def start(self, params):
            self.reinit(params)

        @rule(params=st.dictionaries(st.sampled_from(sorted(PARAMETER_RANGES)), st.floats(0, 1), max_size=3))
        def reinit(self, params):
            counts["reinit"] = counts.get("reinit", 0) + 1
            for state, _ in self.snapshots:
                self.plant.free_state(state)
            self.snapshots.clear()
            values = {k: lo + f * (hi - lo) for k, f in params.items() for lo, hi in [PARAMETER_RANGES[k]]}
            self.plant.initialize(values)
            self.ok, self.t = True, 0.0

        @precondition(lambda self: self.ok)
        @rule(
            u=st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-50, 50), st.floats(-10, 10), st.floats(-1, 2)),
            bad=st.sampled_from([None, math.nan, math.inf]),
            which=st.integers(0, 4),
        )
        def inputs(self, u, bad, which):
            u = list(u)
            if bad is not None:
                u[which] = bad
            try:
                self.plant.set_inputs(u)
            except FMUError as exc:
                assert bad is not None, exc  # only a non-finite input is refused (out of range saturates)
                self.ok = False  # refused: start again before stepping on
                return
            assert bad is None, "a non-finite input was accepted"

        @precondition(lambda self: self.ok)
        @rule(h=st.floats(1e-4, 0.3))
        def step(self, h):
            counts["step"] = counts.get("step", 0) + 1
            try:
                self.plant.do_step(self.t, h)
            except FMUError:
                self.ok = False  # a discarded step leaves it in 'step failed': restart
                return
            self.t += h

        @precondition(lambda self: self.ok and len(self.snapshots) < 4)
        @rule()
        def snapshot(self):
            self.snapshots.append((self.plant.get_state(), (self.t, self.plant.get_real(OUTPUTS))))

        @precondition(lambda self: self.ok and self.snapshots)
        @rule(k=st.integers(0, 3), through_bytes=st.booleans())
        def restore(self, k, through_bytes):
            counts["restore"] = counts.get("restore", 0) + 1
            state, (t, outputs) = self.snapshots[k % len(self.snapshots)]
            if through_bytes:
                copy = self.plant.deserialize_state(self.plant.serialize_state(state))
                self.plant.set_state(copy)
                self.plant.free_state(copy)
            else:
                self.plant.set_state(state)
            assert self.plant.get_real(OUTPUTS) == outputs  # bit for bit
            self.t = t

        @precondition(lambda self: self.ok)
        @invariant()
        def finite(self):
            assert all(math.isfinite(v) for v in self.plant.get_real(OUTPUTS))

    return FMUSequences


def run_machine(state_machine, examples: int, steps: int) -> None:
    """Run a hypothesis state machine for ``examples`` sequences of up to ``steps`` calls each."""
    test = state_machine.TestCase
    test.settings = settings(
        max_examples=examples,
        stateful_step_count=steps,
        deadline=None,
        derandomize=True,  # the same sequences on every run and machine: a failure is reproducible
        suppress_health_check=list(HealthCheck),
    )
    test("runTest").runTest()


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_random_call_sequences_never_break_the_fmu(version):
    counts: dict = {}
    run_machine(machine(version, counts), EXAMPLES, 50)
    # the sequences did reach the FMU (measured: 70-100 sequences, 400-700 steps, 50-150 restores per version)
    assert counts["sequences"] >= EXAMPLES and counts["step"] > 200 and counts["restore"] > 20, counts


# -- SprayerMPC.fmu ------------------------------------------------------------------------------------------------
CONTROLLER_RANGES = {
    "mpc_W_x": (0.0, 50.0),
    "mpc_W_alpha": (0.0, 50.0),
    "mpc_L_u_L": (0.01, 5.0),
    "mpc_du_weight_R": (0.0, 3.0),
    "ref_x_amp1": (-3.0, 3.0),
    "ref_y_freq1": (-2.0, 2.0),
    "m_b": (5.0, 80.0),
}
MEASURED_RANGES = [
    (-20, 20),
    (-20, 20),
    (-300, 300),
    (-300, 300),
    (-50, 50),
    (-50, 50),
    (-30, 30),
    (-5, 5),
    (-5, 5),
    (0, 20),
]


def controller_machine(version: int, counts: dict):
    from sprayer_cosim.cosim.sim.mpc_c import FMUController
    from sprayer_cosim.fmu import fmu_path

    path = fmu_path(version, controller=True)
    diagnostics = ["u_L", "u_R", "status", "iterations", "slack_max"]  # not solve_time: a wall time

    class ControllerSequences(RuleBasedStateMachine):
        def __init__(self):
            super().__init__()
            counts["sequences"] = counts.get("sequences", 0) + 1
            self.fmu = FMUController(path, "mpc", version)
            self.snapshots: list[tuple] = []
            self.ok = False
            self.t = 0.0

        def teardown(self):
            for state, _ in self.snapshots:
                self.fmu.free_state(state)
            self.fmu.close()

        @initialize(
            params=st.dictionaries(st.sampled_from(sorted(CONTROLLER_RANGES)), st.floats(0, 1), max_size=3),
            mode=st.integers(0, 1),
            terminal=st.integers(0, 1),
        )
        def start(self, params, mode, terminal):
            self.reinit(params, mode, terminal)

        @rule(
            params=st.dictionaries(st.sampled_from(sorted(CONTROLLER_RANGES)), st.floats(0, 1), max_size=3),
            mode=st.integers(0, 1),
            terminal=st.integers(0, 1),
        )
        def reinit(self, params, mode, terminal):
            counts["reinit"] = counts.get("reinit", 0) + 1
            for state, _ in self.snapshots:
                self.fmu.free_state(state)
            self.snapshots.clear()
            values = {k: lo + f * (hi - lo) for k, f in params.items() for lo, hi in [CONTROLLER_RANGES[k]]}
            values |= {"mode": float(mode), "mpc_terminal": float(terminal)}
            if terminal and "mpc_W_x" in values:
                values["mpc_W_y"] = values["mpc_W_x"]  # the terminal weight needs W_x = W_y
            self.fmu.initialize(values)
            self.ok, self.t = True, 0.0

        @precondition(lambda self: self.ok)
        @rule(
            f=st.lists(st.floats(0, 1), min_size=10, max_size=10),
            bad=st.sampled_from([None, math.nan, math.inf, -math.inf]),
            which=st.integers(0, 9),
        )
        def inputs(self, f, bad, which):
            y = [lo + v * (hi - lo) for v, (lo, hi) in zip(f, MEASURED_RANGES, strict=True)]
            if bad is not None:
                y[which] = bad
            try:
                self.fmu.set_inputs(y)
            except FMUError as exc:
                assert bad is not None, exc
                self.ok = False
                return
            assert bad is None, "a non-finite measurement was accepted"

        @precondition(lambda self: self.ok)
        @rule(off=st.sampled_from([0.0, 0.0, 0.0, 1e-3, -0.05, 0.1, math.nan, -0.2]))
        def step(self, off):
            counts["step"] = counts.get("step", 0) + 1
            try:
                self.fmu.do_step(self.t, 0.1 + off)
            except FMUError:
                assert off != 0.0, "a step of Ts was refused"
                self.ok = False
                return
            assert off == 0.0, f"a step of {0.1 + off} s (Ts = 0.1 s) was accepted"
            self.t += 0.1

        @precondition(lambda self: self.ok and len(self.snapshots) < 4)
        @rule()
        def snapshot(self):
            self.snapshots.append((self.fmu.get_state(), (self.t, self.fmu.get_real(diagnostics))))

        @precondition(lambda self: self.ok and self.snapshots)
        @rule(k=st.integers(0, 3), through_bytes=st.booleans(), cut=st.integers(0, 40))
        def restore(self, k, through_bytes, cut):
            counts["restore"] = counts.get("restore", 0) + 1
            state, (t, outputs) = self.snapshots[k % len(self.snapshots)]
            if through_bytes:
                blob = self.fmu.serialize_state(state)
                if cut:  # a truncated state is refused, and nothing is restored
                    with pytest.raises(FMUError):
                        self.fmu.deserialize_state(blob[: len(blob) - cut])
                    self.ok = False
                    return
                copy = self.fmu.deserialize_state(blob)
                self.fmu.set_state(copy)
                self.fmu.free_state(copy)
            else:
                self.fmu.set_state(state)
            assert self.fmu.get_real(diagnostics) == outputs  # the same solve, bit for bit
            self.t = t

        @precondition(lambda self: self.ok)
        @invariant()
        def sane(self):
            u_L, u_R, status, iterations, slack = self.fmu.get_real(diagnostics)
            assert -1.0 <= u_L <= 1.0 and -1.0 <= u_R <= 1.0
            assert status in (0, 1, 2, 3, 4) and 0 <= iterations <= 60
            assert slack > -1e-6 if status == 0 else slack == -1.0  # an interior point: S >= 0 within tolerance

    return ControllerSequences


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_random_call_sequences_never_break_the_controller_fmu(version):
    counts: dict = {}
    run_machine(controller_machine(version, counts), EXAMPLES // 2, 40)
    assert counts["sequences"] >= EXAMPLES // 2 and counts["step"] > 100 and counts["restore"] > 10, counts


@pytest.mark.slow
@pytest.mark.parametrize("fmu", ["SprayerRobot", "SprayerMPC"])
@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_random_c_call_sequences_under_asan_and_ubsan(tmp_path, fmu, version):
    """tests/fmu/c/fuzz.c (FMI 2.0 and 3.0), linked with each FMU's sources under AddressSanitizer and UBSan, 3000
    sequences (``python benchmarks/fuzz.py`` runs as many as asked: its figures are in the README)."""
    import shutil
    import sys
    from pathlib import Path

    if not shutil.which("gcc"):
        pytest.skip("gcc is not installed")
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    try:
        import fuzz
    finally:
        sys.path.pop(0)
    exe, token = fuzz.build(fuzz._specs()[fmu], version, tmp_path)
    counts = fuzz.run(exe, token, 3000, seed=1)  # seed 1 found non-finite outputs that a state could not restore
    assert counts["sequences"] == 3000 and counts["calls"] > 50_000
    assert 0.2 < counts["refused"] / counts["calls"] < 0.9  # the hostile calls reach the FMU and are refused


@pytest.mark.parametrize("version", [2, 3])
def test_a_restored_state_recomputes_the_same_duties_with_the_lqr_terminal(version):
    """Found by the controller machine above: start with the LQR terminal, step, get the state, set it back: the
    duties came out 7e-16 apart, because the tail's Riccati solution was cached per (v_r, omega_r) rounded to 1e-6
    but computed at the first exact values seen, which a restored instance sees at another instant. It is now
    computed at the key itself: the same whatever came first."""
    from sprayer_cosim.cosim.sim.mpc_c import FMUController
    from sprayer_cosim.fmu import fmu_path

    names = ["u_L", "u_R", "status", "iterations", "slack_max"]
    with FMUController(fmu_path(version, controller=True), "mpc", version) as f:
        f.initialize({"mode": 0.0, "mpc_terminal": 1.0})
        f.get_real(names)
        f.do_step(0.0, 0.1)
        state = f.get_state()
        before = f.get_real(names)
        f.set_state(state)
        assert f.get_real(names) == before  # bit for bit
        f.free_state(state)
