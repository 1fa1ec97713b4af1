"""`cosim review`'s checks: the branch other than pass of each, reached by a scenario that earns it.

The observability and integration-step failures are tested in test_estimation.py and test_cli.py. Two branches
cannot be reached by a valid scenario: the Hessian's failure (L > 0 makes F'F positive definite) and, in our
search, an unstable unconstrained loop.
"""

import pytest

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.review import FAIL, WARN, review

CASES = [
    # (id, scenario, overrides, check, status, a fragment of its detail)
    ("infeasible-start", "eight", {"mpc.du_max": 1e-5}, "bounds feasible at the start", FAIL, "the first QP failed"),
    (
        "slack-at-start",
        "circle-feasible",
        {"mpc.L": [1e-12, 1e-12], "mpc.W": [1e6, 1e6, 1e6]},
        "bounds feasible at the start",
        WARN,
        "needs the soft speed bounds relaxed by",
    ),
    (
        "unsteered-mode",
        "circle-feasible",
        {"mpc.W": [0.0, 0.0, 0.0]},
        "unconstrained closed loop stable",
        WARN,
        "spectral radius reaches 1",
    ),
    (
        "standing-reference",
        "circle-feasible",
        {"reference.type": "velocity", "reference.v": 0.0, "reference.omega": 0.5},
        "prediction model controllable",
        WARN,
        "at v_r = 0 the lateral error cannot be steered",
    ),
    ("demand-over-bounds", "circle", {}, "reference within the bounds", FAIL, "|v_ref| reaches 2.00 m/s > v_max"),
    (
        "far-start",
        "circle-feasible",
        {"start.x": -2.5},
        "start near the reference",
        WARN,
        "the start is 3.5 m from the reference's first point, its heading 0.00 rad off (beyond 1 m)",
    ),
    (
        "turned-start",
        "circle-feasible",
        {"start.alpha": -1.6},
        "start near the reference",
        WARN,
        "its heading 3.11 rad off (beyond 1.57 rad)",
    ),
    (
        # a 55 kg robot on an eight followed as a path, started 3 m off: it never comes onto the path
        "lost-robot",
        "eight",
        {"path.follow": True, "parameters.m_b": 55.0, "start.x": -2.0, "duration": 30.0},
        "closed loop from the start",
        FAIL,
        "from 3 m off at the start to 2.65 m on average over the last 4 s (2.69 m at the end): the robot does not "
        "come onto its reference",
    ),
    (
        "far-circle",
        "circle-feasible",
        {"reference.radius": 1e6, "path.follow": True},
        "closed loop from the start",
        FAIL,
        "from 1e+06 m off at the start",
    ),
    (
        "diverging-run",
        "circle-feasible",
        {"inputs.F_d.value": 1e9},
        "closed loop from the start",
        FAIL,
        "the run fails: the run diverged at t = 0.1 s",
    ),
]


@pytest.mark.slow
@pytest.mark.parametrize("name, overrides, check, status, fragment", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_each_check_says_what_is_wrong(name, overrides, check, status, fragment):
    checks = {c.name: c for c in review(load_scenario(name, overrides))}
    assert checks[check].status == status and fragment in checks[check].detail, checks[check]
    # and the same check passes on the feasible circle as shipped
    assert {c.name: c for c in review(load_scenario("circle-feasible"))}[check].status == "pass"


def test_a_run_that_comes_onto_its_reference_passes_and_one_still_far_warns():
    good = {c.name: c for c in review(load_scenario("circle-feasible"))}["closed loop from the start"]
    assert good.status == "pass" and good.detail.startswith("ran 10 s: from 1 m off at the start to 0.00326 m")
    # from 4 m off, in 5 s, the robot more than halves its distance but is still more than 0.5 m away at the end
    slow = {c.name: c for c in review(load_scenario("circle-feasible", {"start.x": -3.0, "duration": 5.0}))}
    assert slow["closed loop from the start"].status == WARN, slow["closed loop from the start"]
    assert "still more than sim.lost_m = 0.5 m off at the end" in slow["closed loop from the start"].detail
    velocity = {c.name: c for c in review(load_scenario("velocity-step"))}
    assert velocity["start near the reference"].detail.startswith("velocity mode: the reference is v and omega")
    assert velocity["closed loop from the start"].status == "pass"


def test_a_safe_stop_in_the_closed_loop_fails(monkeypatch):
    from sprayer_cosim.cosim.sim import runner

    real = runner.simulate

    def stopped(sc, **kw):
        result = real(sc, **kw)
        result.meta["safe_stop_time_s"] = 1.5
        return result

    monkeypatch.setattr(runner, "simulate", stopped)
    check = {c.name: c for c in review(load_scenario("circle-feasible", {"duration": 2.0}))}[
        "closed loop from the start"
    ]
    assert check.status == FAIL and check.detail == "the controller stops the robot (a safe stop) at t = 1.5 s"


def test_tracking_is_judged_against_the_tasks_tolerance():
    from sprayer_cosim.cosim.sim.review import PASS, closed_loop_check

    sc = load_scenario("circle-feasible")  # 3.3 mm on average over its last 4 s
    ok = closed_loop_check(sc)
    assert ok.status == PASS and "within sim.track_tolerance = 0.05 m" in ok.detail
    tight = closed_loop_check(load_scenario("circle-feasible", {"sim.track_tolerance": 0.001}))
    assert tight.status == WARN and "beyond what the task allows, sim.track_tolerance = 0.001 m" in tight.detail
    off = closed_loop_check(load_scenario("circle-feasible", {"sim.track_tolerance": 0.0}))
    assert off.status == PASS and "track_tolerance" not in off.detail
