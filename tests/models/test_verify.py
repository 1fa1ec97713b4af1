"""models/verify.py on small systems whose structure is known by hand, and the table it prints.

The paper's models are checked in tests/models/test_error_model.py; here a system built to be uncontrollable, one built
to be unobservable, an integrator and a stable lag show each field of a check taking the value it must.
"""

import math

import control
import numpy as np
import pytest

from sprayer_cosim.models.verify import ModelCheck, check, format_table


def test_an_uncontrollable_and_unobservable_mode_is_counted_and_removed():
    # x1 driven and seen, x2 neither driven nor seen, x3 driven but not seen
    A = np.diag([-1.0, -2.0, -3.0])
    B = np.array([[1.0], [0.0], [1.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    c = check(control.ss(A, B, C, 0), "three lags")
    assert (c.name, c.n_states, c.controllability_rank, c.observability_rank) == ("three lags", 3, 2, 1)
    assert c.minimal_states == 1 and c.removed_states == 2
    assert c.poles == pytest.approx([-3.0, -2.0, -1.0])  # sorted
    np.testing.assert_allclose(c.dc_gain, [[1.0]], rtol=1e-12)  # 1 / (s + 1) at s = 0


def test_ranks_are_judged_against_the_matrices_scale():
    # a mode driven a million times harder than the other: still rank 2, not rank 1
    A = np.diag([-1.0, -2.0])
    B = np.array([[1e6], [1.0]])
    C = np.array([[1.0, 1e-6]])
    c = check(control.ss(A, B, C, 0), "scaled")
    assert c.controllability_rank == 2 and c.observability_rank == 2 and c.minimal_states == 2


def test_an_integrator_has_no_dc_gain_in_continuous_and_in_discrete_time():
    c = check(control.ss([[0.0]], [[1.0]], [[1.0]], 0), "integrator")
    assert c.dc_gain is None and c.poles == [0.0]
    d = check(control.ss([[1.0]], [[0.1]], [[1.0]], 0, 0.1), "sampled integrator")
    assert d.dc_gain is None
    lag = check(control.ss([[0.5]], [[1.0]], [[2.0]], 0, 0.1), "sampled lag")
    np.testing.assert_allclose(lag.dc_gain, [[4.0]], rtol=1e-12)  # 2 / (1 - 0.5); its pole at 0.5 is not at 1
    assert check(control.ss([[1e-10]], [[1.0]], [[1.0]], 0), "near").dc_gain is None  # within 1e-9 of 0: integrating
    np.testing.assert_allclose(check(control.ss([[-1e-6]], [[1.0]], [[1.0]], 0), "slow").dc_gain, [[1e6]], rtol=1e-9)


def test_as_dict_is_json_ready():
    A = np.array([[0.0, 1.0], [-5.0, -2.0]])  # poles -1 +- 2j
    c = check(control.ss(A, [[0.0], [1.0]], [[1.0, 0.0]], 0), "oscillator")
    d = c.as_dict()
    np.testing.assert_allclose(d["poles"], [[-1.0, -2.0], [-1.0, 2.0]], atol=1e-12)
    assert all(type(x) is float for p in d["poles"] for x in p)
    assert d["removed_states"] == 0 and d["name"] == "oscillator"
    np.testing.assert_allclose(d["dc_gain"], [[0.2]], rtol=1e-12)
    assert set(d) == {f.name for f in ModelCheck.__dataclass_fields__.values()} | {"removed_states"}


def test_the_printed_table():
    A = np.array([[0.0, 1.0], [-5.0, -2.0]])
    osc = check(control.ss(A, [[0.0], [1.0]], [[1.0, 0.0]], 0), "oscillator")
    integ = check(control.ss([[0.0]], [[1.0]], [[1.0]], 0), "integrator")
    lines = format_table([osc, integ]).splitlines()
    head = f"{'model':<40} {'n':>2} {'ctrb':>4} {'obsv':>4} {'minreal':>7} {'removed':>7}"
    assert lines[0] == head and lines[1] == "-" * len(head)
    assert lines[2] == f"{'oscillator':<40} {2:>2} {2:>4} {2:>4} {2:>7} {0:>7}"
    assert lines[3] == f"{'integrator':<40} {1:>2} {1:>4} {1:>4} {1:>7} {0:>7}"
    assert lines[4] == ""
    assert lines[5] == "oscillator: poles -1-2j, -1+2j"
    assert lines[6] == "    DC gain [[0.2]]"
    assert lines[7] == "integrator: poles 0" and lines[8] == "    DC gain: infinite (integrating poles)"
    assert len(lines) == 9
    real = check(control.ss([[-math.pi]], [[1.0]], [[1.0]], 0), "lag")
    assert format_table([real]).splitlines()[-2] == "lag: poles -3.142"


def test_the_rank_tolerance_is_ten_times_numpys_own():
    from sprayer_cosim.models.verify import _rank

    tol = 2 * np.finfo(float).eps * 10  # max(M.shape) eps ||M||_2 10, for diag(1, s)
    assert _rank(np.diag([1.0, 0.97 * tol])) == 1 and _rank(np.diag([1.0, 1.03 * tol])) == 2
    assert np.linalg.matrix_rank(np.diag([1.0, 0.97 * tol])) == 2  # numpy's default would call it full
    assert _rank(3.0 * np.diag([1.0, 0.97 * tol])) == 1  # relative to the matrix's norm
    many = np.diag([1.0] * 8 + [3e-14])  # 2-norm 1, Frobenius norm 2.8: the tolerance is 2e-14 by the 2-norm
    assert _rank(many) == 9


def test_a_check_prints_nothing_and_an_integrator_is_a_pole_closer_than_1e_9(capsys):
    at = check(control.ss([[-1e-9]], [[1.0]], [[1.0]], 0), "edge")  # 1e-9 from the origin: not integrating
    np.testing.assert_allclose(at.dc_gain, [[1e9]], rtol=1e-9)
    three = check(control.ss(np.diag([-1.0, -2.0, -3.0]), [[1.0], [0.0], [1.0]], [[1.0, 0.0, 0.0]], 0), "removes")
    assert three.minimal_states == 1
    assert capsys.readouterr().out == ""  # minreal is asked not to print what it removed


def test_the_standard_checks_are_the_three_models_at_the_given_parameters_and_sample_time():
    from sprayer_cosim.models.error_model import augmented_statespace
    from sprayer_cosim.models.parameters import Parameters
    from sprayer_cosim.models.plant import linear_model
    from sprayer_cosim.models.verify import standard_checks

    heavy = Parameters().replace(m_b=60.0)
    checks = standard_checks(heavy)
    assert [c.name for c in checks] == [
        "dynamic model (eq. 9), continuous",
        "augmented (eq. 21), v_r = 1 m/s",
        "augmented (eq. 21), v_r = 0",
    ]
    np.testing.assert_allclose(checks[0].poles, np.sort_complex(linear_model(heavy).poles()), rtol=1e-12)
    assert not np.allclose(checks[0].poles, standard_checks()[0].poles)  # the parameters reach the model
    aug = augmented_statespace(heavy, 0.1, 1.0, math.pi / 4)
    np.testing.assert_allclose(checks[1].poles, np.sort_complex(aug.poles()), rtol=1e-12)  # sampled at 0.1 s
    assert all(c.n_states == n for c, n in zip(checks, (4, 9, 9), strict=True))
    slow = standard_checks(heavy, Ts=0.5)
    assert not np.allclose(slow[1].poles, checks[1].poles)


def test_poles_print_as_real_only_when_their_imaginary_part_is_zero():
    from sprayer_cosim.models.verify import _fmt_pole

    assert _fmt_pole(complex(-1.0, 0.5)) == "-1+0.5j" and _fmt_pole(complex(-1.0, 1e-13)) == "-1"
    assert _fmt_pole(complex(-1.0, 1e-12)) == "-1+1e-12j"  # below 1e-12 only
    lag = check(control.ss([[-3.0]], [[1.0]], [[1.0]], 0), "third")
    assert format_table([lag]).splitlines()[-1] == "    DC gain [[0.3333]]"  # four significant digits
