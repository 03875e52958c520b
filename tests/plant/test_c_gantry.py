"""The gantry's C twin (runner/csim/plant.c, runner.plant.c_gantry.CGantry) against the
Python reference (runner/plant/gantry.py, pto.py): the same register
sequences, faults and scan times must give the same inputs scan by scan and
the same state record at the end, every pulse burst included.  Needs only a
C compiler, not matiec."""

from __future__ import annotations

import copy
import pickle

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from codegen.config import load_config
from runner import csim
from runner.plant import c_gantry
from runner.plant.faults import DriveBlocked, EStop, LimitTrip, LostPulses
from runner.plant.gantry import Gantry
from runner.plant.records import GantryParams
from runner.signals import PLANT_INPUTS, PLANT_OUTPUTS, names


@pytest.fixture(scope="module", autouse=True)
def library(csim_lib):
    return csim_lib


@pytest.fixture(scope="module")
def params():
    return GantryParams.from_config(load_config(None))


IDLE = {
    name: (0.0 if kind == "REAL" else 0 if kind == "UDINT" else False)
    for name, kind in PLANT_OUTPUTS
}


def same(a, b) -> bool:
    """Equal values of equal types (True == 1 is not enough)."""
    return repr(a) == repr(b)


def run_both(params, faults, scans, dt):
    """Drive the Python gantry and its C twin through ``scans`` (a list of
    output dicts); assert equal inputs after every scan; return both."""
    py, c = Gantry(params, faults), c_gantry.CGantry(params, faults)
    assert same(py.initial_inputs(), c.initial_inputs())
    for k, outputs in enumerate(scans):
        a, b = py.apply(outputs, k * dt, dt), c.apply(outputs, k * dt, dt)
        assert same(a, b), f"scan {k}: {a} != {b}"
    assert same(py.state(), c.state())
    assert py.position_m() == c.position_m()
    return py, c


# ---------------------------------------------------------------- register sequences

FREQS = st.sampled_from(
    [0.0, 0.5, 50.0, 333.3, 1000.0, 1666.667, 2500.0, 99999.99, 100000.0, 150000.0]
)


@st.composite
def axis_segments(draw, prefix):
    """A few held register settings of one axis, each for some scans."""
    out = []
    preset = 0
    for _ in range(draw(st.integers(1, 6))):
        preset = draw(
            st.one_of(st.integers(0, 4000), st.just(preset), st.integers(2**32 - 50, 2**32 - 1))
        )
        regs = {
            prefix + "Enable": draw(st.booleans() | st.just(True)),
            prefix + "Freq": draw(FREQS),
            prefix + "Dir": draw(st.booleans()),
            prefix + "Preset": preset,
            prefix + "NextFreq": draw(FREQS),
            prefix + "NextDir": draw(st.booleans()),
            prefix + "NextCount": draw(st.integers(0, 600)),
            prefix + "NextValid": draw(st.booleans()),
        }
        out.append((draw(st.integers(1, 40)), regs))
    return out


def flatten(segments) -> list[dict]:
    scans = []
    for n, regs in segments:
        scans += [regs] * n
    return scans


@st.composite
def scenarios(draw):
    x, y = flatten(draw(axis_segments("X"))), flatten(draw(axis_segments("Y")))
    n = max(len(x), len(y))
    x += [x[-1]] * (n - len(x))
    y += [y[-1]] * (n - len(y))
    aux = draw(st.lists(st.tuples(st.booleans(), st.booleans()), min_size=1, max_size=5))
    dt = draw(st.sampled_from([1e-3, 5e-4, 2e-3]))
    scans = []
    for k in range(n):
        gripper, tray = aux[k * len(aux) // n]
        scans.append({**IDLE, **x[k], **y[k], "Gripper": gripper, "TrayAdvance": tray})
    horizon = n * dt
    when = st.floats(0.0, horizon, allow_nan=False)
    axis = st.sampled_from(["x", "y"])
    fault = st.one_of(
        st.builds(EStop, when, st.one_of(st.none(), st.floats(horizon, 2 * horizon + 1))),
        st.builds(DriveBlocked, axis, when),
        st.builds(LostPulses, axis, st.integers(1, 50), when),
        st.builds(LimitTrip, axis, when, st.one_of(st.none(), st.floats(horizon, 2 * horizon + 1))),
    )
    return scans, tuple(draw(st.lists(fault, max_size=4))), dt


@settings(max_examples=200, deadline=None)
@given(scenarios())
@pytest.mark.slow
def test_c_twin_equals_the_python_gantry(params, case):
    scans, faults, dt = case
    run_both(params, faults, scans, dt)


def test_a_steady_train_a_queued_section_and_clamping(params):
    """The hot path (one burst across many intervals), a queued segment taken
    at the stop point, lost pulses, a frequency clamped to the maximum."""
    dt = 1e-3
    scans = [
        {
            **IDLE,
            "XEnable": True,
            "XFreq": 1000.0,
            "XDir": True,
            "XPreset": 300,
            "XNextFreq": 2000.0,
            "XNextDir": True,
            "XNextCount": 400,
            "XNextValid": True,
            "YEnable": True,
            "YFreq": 150000.0,
            "YPreset": 2**32 - 1,
            "YDir": False,
        }
    ] * 600
    _py, c = run_both(params, (LostPulses("x", 5, 0.05),), scans, dt)
    state = c.state()
    assert state.x.log.switches == [0.3] and state.y.clamped_intervals == 600
    assert state.x.pulses_total == 700 and state.x.position == 695 and not state.x.running
    # the train, five pulses lost one a scan, the train again, the queued segment
    assert [b[3] for b in state.x.log.bursts] == [1, 0, 0, 0, 0, 0, 1, 1]


def test_faults_and_the_plant_around_the_axes(params):
    """E-stop, limit trips, a blocked drive, the gripper and the tray drive:
    fault_times in the order the faults were injected, the event logs."""
    dt = 1e-3
    n = round(params.tray_advance_time_s / dt) + 20
    scans = [
        {
            **IDLE,
            "YEnable": True,
            "YFreq": 1000.0,
            "YPreset": 5000,
            "Gripper": k > 10,
            "TrayAdvance": k > 5,
        }
        for k in range(n)
    ]
    faults = (LimitTrip("y", 0.2, 0.25), EStop(0.03, 0.05), DriveBlocked("y", 0.1), EStop(0.3))
    py, c = run_both(params, faults, scans, dt)
    state = c.state()
    assert list(state.log.fault_times) == ["estop", "drive_blocked:y", "limit:y"]
    assert state.log.limit_open == [(0.2, "y")] and state.y.blocked
    assert state.rows_advanced == 1 and state.gripper_closed
    assert state.unfired_faults == [] and py.state().unfired_faults == []


def test_unfired_faults_are_reported_alike(params):
    late = (LostPulses("x", 3, 10.0), EStop(0.0005))
    py, c = run_both(params, late, [IDLE] * 5, 1e-3)
    assert c.state().unfired_faults == [late[0]] == py.state().unfired_faults


def test_inputs_come_in_the_order_of_their_definition(params):
    assert tuple(c_gantry.CGantry(params).initial_inputs()) == names(PLANT_INPUTS)
    assert tuple(Gantry(params).initial_inputs()) == names(PLANT_INPUTS)


def test_the_state_shares_nothing_with_the_model(params):
    for gantry in (Gantry(params), c_gantry.CGantry(params)):
        out = {**IDLE, "XEnable": True, "XFreq": 2000.0, "XPreset": 10}
        gantry.apply(out, 0.0, 1e-3)
        state = gantry.state()
        before = repr(state)
        gantry.apply(out, 1e-3, 1e-3)
        gantry.apply({**IDLE, "Gripper": True}, 2e-3, 1e-3)
        assert repr(state) == before
        assert gantry.state().x.count == 4 and state.x.count == 2


def test_the_c_gantry_refuses_more_faults_than_it_holds(params):
    with pytest.raises(ValueError, match="at most 32"):
        c_gantry.CGantry(params, tuple(EStop(float(i)) for i in range(csim.MAX_FAULTS + 1)))
    c_gantry.CGantry(params, tuple(EStop(float(i)) for i in range(csim.MAX_FAULTS)))


def test_a_closed_c_gantry_refuses_use(params):
    c = c_gantry.CGantry(params)
    c.close()
    c.close()  # twice is harmless
    for use in (c.state, c.initial_inputs, c.position_m, lambda: c.apply(IDLE, 0.0, 1e-3)):
        with pytest.raises(ValueError, match="closed"):
            use()


def test_the_earliest_of_several_estops_is_logged_by_both_twins(params):
    """Faults given out of time order: both gantries take them in time order,
    so the log names the E-stop pressed first."""
    faults = (EStop(1e-3), EStop(1e-9))  # both pressed by the first check, at 1 ms
    py, c = run_both(params, faults, [IDLE] * 4, 0.001)
    assert py.state().log.fault_times == c.state().log.fault_times == {"estop": 1e-9}


def test_the_c_log_carries_its_bursts_packed_as_the_kernels_pack_them(csim_lib):
    """CGantry's pulse logs are C's pa_burst records (runner.csim.PackedBursts);
    the path kernels take those bytes instead of packing the bursts, so they
    must be the lists' own packing (by strided columns), byte for byte, and a
    finished log is indexed once (a Python log, a list that may grow, is not)."""
    from runner.sim.path_kernel import packed_bursts
    from runner.sim.pulse_accounting import AxisPulses

    params = GantryParams.from_config(load_config(None))
    c = c_gantry.CGantry(params)
    out = {**IDLE, "XEnable": True, "XFreq": 900.0, "XDir": True, "XPreset": 40}
    out |= {"YEnable": True, "YFreq": 333.3, "YDir": False, "YPreset": 7}
    for k in range(80):
        c.apply(out, k * 1e-3, 1e-3)
    state = c.state()
    for log in (state.x.log, state.y.log):
        assert log is not None
        packed = getattr(log.bursts, "packed", None)
        assert len(log.bursts) and packed
        index = AxisPulses.from_log(log, 0)
        assert AxisPulses.from_log(log, 0) is index
        repacked = AxisPulses(list(log.bursts), log.starts, 0)  # lists: packed here
        assert packed_bursts(index) is packed
        assert packed_bursts(repacked) == packed_bursts(index)
        again = pickle.loads(pickle.dumps(log))  # the plant server pickles states
        assert again == log and not again.derived and copy.deepcopy(log) == log
    py_log = Gantry(params).state().x.log
    assert py_log is not None and isinstance(py_log.bursts, list)
    assert AxisPulses.from_log(py_log, 0) is not AxisPulses.from_log(py_log, 0)
