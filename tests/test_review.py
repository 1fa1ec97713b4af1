"""`cosim review`'s checks: the branch other than pass of each, reached by a scenario that earns it.

The observability and integration-step failures are tested in test_estimation.py and test_cli.py. Two branches
cannot be reached by a valid scenario: the Hessian's failure (L > 0 makes F'F positive definite) and, in our
search, an unstable unconstrained loop.
"""

import pytest

from sprayer_cosim.cosim.review import FAIL, WARN, review
from sprayer_cosim.cosim.scenario import load_scenario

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
]


@pytest.mark.parametrize("name, overrides, check, status, fragment", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_each_check_says_what_is_wrong(name, overrides, check, status, fragment):
    checks = {c.name: c for c in review(load_scenario(name, overrides))}
    assert checks[check].status == status and fragment in checks[check].detail, checks[check]
    # and the same check passes on the feasible circle as shipped
    assert {c.name: c for c in review(load_scenario("circle-feasible"))}[check].status == "pass"
