"""The dynamic plant (runner/plant/dynamic.py) and its C twin (plant.c's
dynamic mode, runner.plant.c_gantry.CGantry with motors): the same register
sequences, faults and scan times must give the same inputs scan by scan and
the same state record, the motors' samples included, bit for bit.  And the
plant itself: the rotor follows the pulses, its encoder counts the rotor,
its record holds what the metrics need.  Needs only a C compiler."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from test_c_gantry import IDLE, same, scenarios

from codegen.config import config_with, load_config
from codegen.errors import PickarmError
from runner.plant import c_gantry
from runner.plant.dynamic import DynamicGantry, motor_params
from runner.plant.faults import LostPulses
from runner.plant.gantry import Gantry
from runner.plant.plants import PLANTS, make_plant
from runner.plant.records import GantryParams

CONFIG = config_with(
    load_config(None),
    {"load.x.encoder_counts_per_rev": 4000, "load.y.encoder_counts_per_rev": 1000},
)


@pytest.fixture(scope="module", autouse=True)
def library(csim_lib):
    return csim_lib


@pytest.fixture(scope="module")
def params():
    return GantryParams.from_config(CONFIG)


@pytest.fixture(scope="module")
def motors():
    return motor_params(CONFIG)


def run_both(params, motors, faults, scans, dt):
    py = DynamicGantry(params, motors, faults)
    c = c_gantry.CGantry(params, faults, motors=motors)
    assert same(py.initial_inputs(), c.initial_inputs())
    for k, outputs in enumerate(scans):
        a, b = py.apply(outputs, k * dt, dt), c.apply(outputs, k * dt, dt)
        assert same(a, b), f"scan {k}: {a} != {b}"
        assert py.position_m() == c.position_m()
    assert py.state() == c.state()
    return py, c


@settings(max_examples=30, deadline=None)
@given(scenarios())
@pytest.mark.slow
def test_c_twin_equals_the_python_dynamic_plant(params, motors, case):
    scans, faults, dt = case
    run_both(params, motors, faults, scans[:120], dt)


@settings(max_examples=60, deadline=None)
@given(scenarios())
@pytest.mark.slow
def test_the_kinematic_c_twin_counts_its_ideal_encoder_as_python_does(params, case):
    """The kinematic plant's ideal encoders (4000 and 1000 counts a
    revolution here) in C and in Python, on the same random sequences."""
    scans, faults, dt = case
    py, c = Gantry(params, faults), c_gantry.CGantry(params, faults)
    for k, outputs in enumerate(scans):
        a, b = py.apply(outputs, k * dt, dt), c.apply(outputs, k * dt, dt)
        assert same(a, b), f"scan {k}: {a} != {b}"
    assert py.state() == c.state()


@pytest.mark.slow
def test_a_train_the_rotor_follows_and_the_encoder_counts(params, motors):
    """A start at the start-stop rate, a queued faster section, five pulses
    the drive never gets: the rotor ends where the pulses it took leave it,
    its encoder within a count of the rotor's angle."""
    scans = [
        {
            **IDLE,
            "XEnable": True,
            "XFreq": 333.3,
            "XDir": True,
            "XPreset": 50,
            "XNextFreq": 900.0,
            "XNextDir": True,
            "XNextCount": 80,
            "XNextValid": True,
        }
    ] * 400
    _py, c = run_both(params, motors, (LostPulses("x", 5, 0.05),), scans, 1e-3)
    state = c.state()
    assert state.x.pulses_total == 130 and state.x.position == 125  # the rotor, settled
    assert len(state.motor.t) == 400 == len(state.motor.x.pos)
    assert len(state.motor.x.at_steps) == 125 and len(state.motor.y.at_steps) == 0
    inputs = c.apply({**IDLE}, 0.4, 1e-3)
    assert abs(inputs["XEncoder"] - 125 * 4000 / 200) <= 2  # 20 counts a pulse
    assert inputs["YEncoder"] == 0
    # it followed: within 2 full steps of the field, which the interpolating
    # drive's filter holds 900 Hz x command_filter_s behind the pulses
    assert max(state.motor.x.lag_peak) < 2.0 + 900.0 * motors[0].command_filter_s


def test_the_record_is_a_copy_and_the_samples_bound_the_scan(params, motors):
    py = DynamicGantry(params, motors)
    out = {**IDLE, "YEnable": True, "YFreq": 333.3, "YDir": False, "YPreset": 20}
    for k in range(100):
        py.apply(out, k * 1e-3, 1e-3)
    state = py.state()
    before = repr(state.motor)
    py.apply(out, 0.1, 1e-3)
    assert repr(state.motor) == before
    y = state.motor.y
    # lag_peak is the lag behind the drive's field; an interpolating drive's
    # field trails the pulse count by at most the filter's delay at this rate
    # (333.3 pulses/s x tau_f) and the staircase's one pulse
    py_y = motors[1]
    lead = (333.3 * py_y.command_filter_s + 1.0) / py_y.microstepping if py_y.interpolate else 0.0
    for k in range(100):
        assert y.pos_min[k] <= y.pos[k] <= y.pos_max[k]
        assert y.lag_peak[k] >= abs(y.cmd[k] - y.pos[k]) - lead - 1e-12
    assert y.cmd[-1] == (840 - 20) / 1 and state.y.position == 820


def test_the_c_record_is_a_copy_and_a_later_state_adds_the_scans_since(params, motors):
    """CGantry takes the samples out of C at each state(): a record given
    before is left as it was, a later one holds every scan, as Python's."""
    py = DynamicGantry(params, motors)
    c = c_gantry.CGantry(params, motors=motors)
    out = {**IDLE, "XEnable": True, "XFreq": 333.3, "XDir": True, "XPreset": 30}
    for k in range(60):
        py.apply(out, k * 1e-3, 1e-3), c.apply(out, k * 1e-3, 1e-3)
    first_py, first_c = py.state(), c.state()
    before = repr(first_c.motor)
    assert first_c == first_py and len(first_c.motor.t) == 60
    assert c.state() == first_py  # nothing new: the same samples again
    for k in range(60, 100):
        py.apply(out, k * 1e-3, 1e-3), c.apply(out, k * 1e-3, 1e-3)
    assert repr(first_c.motor) == before
    later = c.state()
    assert later == py.state() and len(later.motor.t) == 100
    assert later.motor.x.pos[:60] == first_c.motor.x.pos


def test_plants_are_named_as_the_configuration_names_them():
    from codegen.config import PLANTS as NAMES

    assert tuple(PLANTS) == NAMES
    assert type(make_plant(load_config(None))) is Gantry
    assert (
        type(make_plant(config_with(load_config(None), {"simulation.plant": "dynamic"})))
        is DynamicGantry
    )


def test_a_motor_that_does_not_fit_the_drive_is_refused_in_one_line():
    config = config_with(
        load_config(None), {"simulation.plant": "dynamic", "motor.rotor_teeth": 40}
    )
    with pytest.raises(PickarmError, match="rotor_teeth"):
        make_plant(config)


def test_the_c_twin_refuses_a_motor_of_other_steps_per_revolution(params, motors, library):
    import dataclasses

    wrong = dataclasses.replace(motors[0], microstepping=2)
    with pytest.raises(MemoryError):
        c_gantry.CGantry(params, (), motors=(wrong, motors[1]))
    with pytest.raises(ValueError):
        DynamicGantry(params, (wrong, motors[1]))


def test_the_kinematic_ideal_encoder_rounds_half_up(params):
    """counts = round half up of steps x counts / pulses per revolution, in
    integers, for either sign (1000 counts: 5 a pulse; a half count lands up)."""
    p = GantryParams.from_config(
        config_with(load_config(None), {"load.y.encoder_counts_per_rev": 100})
    )
    assert [p.encoder_count(1, n) for n in (-3, -2, -1, 0, 1, 2, 3)] == [-1, -1, 0, 0, 1, 1, 2]
    assert params.encoder_count(0, -7) == -140 and p.encoder_count(0, 99) == 0
    for n in range(-50, 50):
        assert p.encoder_count(1, n) == math.floor(n * 100 / 200 + 0.5)
