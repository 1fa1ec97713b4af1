"""cosim/control/codegen.py: the C controller's QP map, cvxpy's canonical data of the one problem definition."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def test_the_committed_qp_map_is_what_cvxpy_gives_now():
    """The C controller's QP is cvxpy's canonical data of cosim/control/mpc/problem.py's problem, not a second one."""
    from sprayer_cosim.cosim.control.codegen import generate

    for name, text in generate().items():
        assert (ROOT / "fmu" / "c" / "mpc" / name).read_text() == text, (
            f"fmu/c/mpc/{name} is stale: python -m sprayer_cosim.cosim.control.codegen"
        )
