"""cosim/control/mpc/horizon.py: the step's affine outputs, from one matrix, against the stages written out."""

import numpy as np
import pytest

from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.models.parameters import Parameters

P = Parameters()


@pytest.mark.parametrize(
    ("mode", "settings"),
    [("tracking", {}), ("tracking", {"velocity_model": "current", "i_max": 8.0, "terminal": "none"}),
     ("tracking", {"velocity_model": "trapezoid", "terminal": "none"}), ("velocity", {"W": (10.0, 5.0)})],
)  # fmt: skip
def test_one_matrix_gives_every_output_as_the_horizon_written_stage_by_stage(mode, settings):
    """Horizon.outputs on one input column (the stages written out) against the step's matrix-vector product:
    equal to rounding for every output, those of each step and the others, at an input where none is zero."""
    mpc = LTVMPC(MPCConfig(**settings), P, mode)
    h = mpc.condenser.horizon
    rng = np.random.default_rng(2)
    s = rng.normal(0, 1, h.L.shape[1])
    s[-1] = 1.0
    st = h.stages(s[: h.config.P + 1], s[h.config.P + 1 : 2 * h.config.P + 2], np.zeros(h.config.P + 1),
                  s[2 * h.config.P + 2 : -3], s[-3:-1])  # fmt: skip
    direct = h.outputs(s[:, None])
    assert set(direct) == set(h.layout) | set(h.layout_more)
    for name, want in direct.items():
        got = st.out(name)
        assert got.shape == want.shape[:-1], name
        np.testing.assert_allclose(got, want[..., 0], rtol=1e-12, atol=1e-12, err_msg=name)
        assert np.abs(want).max() > 0, name
    assert ("h_i" in h.layout) == (h.config.i_max > 0)  # the currents' rows only where they are bounded


def test_the_stages_error_state_is_the_controllers_and_a_given_one_comes_back():
    """z0 from the measured state (Horizon's affine map) equals LTVMPC.error_state's; a given z0 is the stages'."""
    from sprayer_cosim.cosim.config.scenario import load_scenario
    from sprayer_cosim.models.trajectories import ReferencePoint, reference

    sc = load_scenario("eight")
    mpc = LTVMPC(sc.mpc, sc.parameters, sc.mode)
    ref = reference(sc.reference, 1.3 + np.arange(sc.mpc.P + 1) * sc.mpc.Ts)
    meas = dict(i_L=1.2, i_R=2.1, omega_L=11.0, omega_R=9.5, v=0.4, omega=-0.3, x=0.3, y=0.1, alpha=3.0, d_F=1.5)
    stages, _ = mpc.stages(ref, meas)
    x_ref, _ = mpc.steady_states(ref.v[:1], ref.omega[:1], np.array([1.5, 0.0]))
    ref0 = ReferencePoint(*(float(getattr(ref, k)[0]) for k in ("x", "y", "alpha", "v", "omega")))
    np.testing.assert_allclose(stages.z0, mpc.error_state(meas, ref0, x_ref[:, 0]), rtol=0, atol=1e-12)
    z0 = np.arange(1.0, 10.0) / 10
    given, _ = mpc.stages(ref, {"d_F": 1.5}, z0=z0)
    np.testing.assert_allclose(given.z0, z0, rtol=0, atol=1e-12)
