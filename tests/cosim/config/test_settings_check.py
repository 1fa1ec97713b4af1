"""``check_setting``: a sweep's dotted settings, checked against every key a scenario has before anything runs.

What mutation testing of cosim/config/scenario.py found unchecked (benchmarks/mutation.py): each table's known keys,
the messages that list them, and a setting that names a table instead of a value.
"""

import dataclasses

import pytest

from sprayer_cosim.cosim.config.catalog import builtin_raw
from sprayer_cosim.cosim.config.scenario import check_setting
from sprayer_cosim.cosim.config.settings import SIGNAL_KEYS, SIGNAL_NAMES, TOP_KEYS
from sprayer_cosim.cosim.config.spraying import FieldConfig, SprayConfig
from sprayer_cosim.cosim.config.tables import (
    MEASURABLE,
    PLANT_NAMES,
    EstimatorConfig,
    MPCConfig,
    PathConfig,
    PILConfig,
    SimConfig,
)
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.models.parameters import Parameters

VALUES = (
    [f"mpc.{f.name}" for f in dataclasses.fields(MPCConfig)]
    + [f"sim.{f.name}" for f in dataclasses.fields(SimConfig)]
    + [f"parameters.{n}" for n in Parameters.__dataclass_fields__]
    + [f"model.{n}" for n in Parameters.__dataclass_fields__]
    + ["start.x", "start.y", "start.alpha", "measurement.delay", "measurement.outputs", "plant.fmu"]
    + [f"measurement.noise.{n}" for n in MEASURABLE]
    + [f"estimator.{f.name}" for f in dataclasses.fields(EstimatorConfig)]
    + [f"path.{f.name}" for f in dataclasses.fields(PathConfig)]
    + [f"pil.{f.name}" for f in dataclasses.fields(PILConfig)]
    + [f"field.{f.name}" for f in dataclasses.fields(FieldConfig)]
    + [f"spray.{f.name}" for f in dataclasses.fields(SprayConfig)]
    + [f"plant.names.{n}" for n in PLANT_NAMES]
    + [f"inputs.{s}.{k}" for s in SIGNAL_NAMES for k in ("type", *(k for ks in SIGNAL_KEYS.values() for k in ks))]
    + sorted(
        TOP_KEYS
        - {"base", "mpc", "sim", "parameters", "start", "inputs", "measurement", "estimator"}
        - {"reference", "plant", "path", "model", "field", "spray", "pil"}
    )  # fmt: skip
)


@pytest.mark.parametrize("key", VALUES)
def test_every_value_a_scenario_has_is_a_setting(key):
    check_setting(key)


@pytest.mark.parametrize(
    "key, said",
    [
        ("base", "unknown setting 'base' (top-level keys: "),
        ("mpc.Pp", "'mpc' has no key 'Pp'; did you mean 'mpc.P'? (known: L, P, Ts, W, corridor,"),
        ("duraton", "unknown setting 'duraton'; did you mean 'duration'? (top-level keys: "),
        (
            "sim.h",
            "'sim' has no key 'h' (known: exchange, fmi_version, h_int, lost_m, plausible_current, record_step, "
            "track_tolerance)",
        ),
        ("parameters.mass", "'parameters' has no key 'mass' (known: A_pipe, C_rr, J_B, J_m,"),
        ("start.z", "'start' has no key 'z' (known: alpha, x, y)"),
        ("inputs.F_x.value", "'inputs' has no key 'F_x'; did you mean 'inputs.F_d'? (known: F_d, T_d, spray)"),
        ("inputs.F_d.amplitude", "'inputs.F_d' has no key 'amplitude' (known: before, period, seed, slope, std,"),
        ("measurement.noise.speed", "'measurement.noise' has no key 'speed' (known: alpha, i_L, i_R,"),
        ("measurement.delay.x", "'measurement.delay' has no key 'x' (known: none)"),
        ("estimator.gain", "'estimator' has no key 'gain' (known: disturbance, n_sub,"),
        ("plant.names.speed", "'plant.names' has no key 'speed' (known: A_pipe,"),
        ("plant.fmu.x", "'plant.fmu' has no key 'x' (known: none)"),
        (
            "path.pace",
            "'path' has no key 'pace'; did you mean 'path.accel'? (known: accel, follow, margin, speed, wait)",
        ),
        ("reference.radius", "'reference' has no key 'radius' (known: type)"),
        ("duration.x", "'duration' has no key 'x' (known: none)"),
        ("measurement.noise", "setting 'measurement.noise' names a table, not a value"),
        ("inputs.F_d", "setting 'inputs.F_d' names a table, not a value"),
        ("plant.names", "setting 'plant.names' names a table, not a value"),
        ("start", "setting 'start' names a table, not a value"),
    ],
)
def test_a_setting_no_scenario_has_is_refused_with_the_keys_there_are(key, said):
    with pytest.raises(ScenarioError) as err:
        check_setting(key)
    assert said in str(err.value)


def test_reference_keys_are_the_base_scenarios():
    base = builtin_raw("circle")
    for key in base["reference"]:
        check_setting(f"reference.{key}", base)
    check_setting("reference.type", base)
    with pytest.raises(ScenarioError, match="'reference' has no key 'a'"):
        check_setting("reference.a", base)  # the eight's key, not the circle's
    check_setting("reference.a", builtin_raw("eight"))
