"""Faults through the real soft PLC: the program of plc/ on a real backend
(the embedded engine always; matiec too when iec2c is found) against the gantry."""

from __future__ import annotations

import numpy as np
import pytest

from codegen.config import load_config
from codegen.plan import plan as make_plan
from runner.gantry import DriveBlocked, EStop, LimitTrip, LostPulses
from runner.simulate import SimOptions, error_names, simulate
from runner.trace import read_trace


@pytest.fixture(scope="module", params=["engine", "matiec"])
def backend(request):
    if request.param == "matiec":
        request.getfixturevalue("matiec")
    else:
        pytest.importorskip("runner.engine")
    return request.param


@pytest.fixture(scope="module")
def planned():
    return make_plan(load_config(None))


@pytest.fixture(scope="module")
def names():
    return {v: k for k, v in error_names().items()}


def run(backend, planned, tmp_path, faults=(), rows=1, reset_after=None, trace=True):
    options = SimOptions(rows=rows, backend=backend, faults=tuple(faults),
                         trace=tmp_path / "trace.csv" if trace else None,
                         reset_after_fault_s=reset_after, build_dir=tmp_path / "build")
    return simulate(planned.config, options, plan=planned)


def window(result, name):
    return next(m for m in result.moves if m.name == name)


@pytest.fixture(scope="module")
def clean(backend, planned, tmp_path_factory):
    return run(backend, planned, tmp_path_factory.mktemp("clean"), rows=2, trace=False)


def mid_arc1(clean):
    arc = window(clean, "arc1")
    return round(arc.t_start_s + arc.planned_s / 2, 3)


def all_pulse_times(result):
    return np.concatenate([result.gantry.x.log.pulse_times()[0], result.gantry.y.log.pulse_times()[0]])


def test_clean_run_is_clean(clean):
    assert clean.record.stop_reason == "done" and not clean.plc_faults
    assert all(m.complete and m.x.endpoint_error == 0 and m.y.endpoint_error == 0 for m in clean.moves)


def test_estop_mid_move_zeroes_both_outputs_within_one_scan(backend, planned, clean, names, tmp_path):
    t_e = mid_arc1(clean)
    result = run(backend, planned, tmp_path, [EStop(t_e)])
    assert [code for _, code in result.plc_faults] == [names["ERR_ESTOP"]]
    rows = read_trace(tmp_path / "trace.csv")
    first = next(r for r in rows if r["EStopOk"] == 0)
    assert first["t_s"] == pytest.approx(t_e)
    # the very scan that saw the E-stop left both pulse outputs off
    assert first["XEnable"] == first["YEnable"] == 0
    assert first["XFreq"] == first["YFreq"] == 0
    assert first["XNextValid"] == first["YNextValid"] == 0
    # ... and no pulse followed
    assert all_pulse_times(result).max() <= t_e + 1e-12
    assert not window(result, "arc1").complete


def test_tripped_limit_switch_stops_the_move_with_a_named_fault(backend, planned, clean, names, tmp_path):
    t_l = mid_arc1(clean)
    result = run(backend, planned, tmp_path, [LimitTrip("y", t_l)])
    assert [code for _, code in result.plc_faults] == [names["ERR_YLIMIT"]]
    assert all_pulse_times(result).max() <= t_l + 1e-12
    assert result.record.stop_reason == "fault"


def test_blocked_drive_is_caught_by_the_section_supervision(backend, planned, clean, names, tmp_path):
    t_b = mid_arc1(clean)
    result = run(backend, planned, tmp_path, [DriveBlocked("x", t_b)], trace=False)
    assert len(result.plc_faults) == 1
    t_fault, code = result.plc_faults[0]
    assert code == names["X ERR_TIMEOUT"]
    # caught within the supervision limit of the longest section (1.5 x + margin)
    longest = max(planned.tables.arc1.durations_s)
    assert t_b < t_fault <= t_b + 1.5 * longest + 0.01


def test_lost_pulses_are_invisible_to_the_plc_but_show_as_endpoint_error(backend, planned, clean,
                                                                          tmp_path):
    t_l = mid_arc1(clean)
    result = run(backend, planned, tmp_path, [LostPulses("x", 5, t_l)], trace=False)
    assert not result.plc_faults
    arc = window(result, "arc1")
    assert arc.complete and arc.x.endpoint_error == -5 and arc.y.endpoint_error == 0


def test_reset_clears_a_latched_fault_and_the_next_cycle_runs_clean(backend, planned, clean, names,
                                                                     tmp_path):
    # E-stop while the tray advances (carriage at home), released 0.1 s later
    t_e = round(clean.gantry.log.tray_advances[0] - 0.1, 3)
    result = run(backend, planned, tmp_path, [EStop(t_e, t_e + 0.1)], rows=2, reset_after=0.3,
                 trace=False)
    assert [code for _, code in result.plc_faults] == [names["ERR_ESTOP"]]
    assert result.record.stop_reason == "done"
    presses = [b for _, b in result.record.operator.presses]
    assert presses == ["Start", "Reset", "Start"]
    restart = result.record.operator.presses[-1][0]
    after = [m for m in result.moves if m.t_start_s > restart]
    assert [m.name for m in after][:4] == ["descent", "lift", "arc1", "arc1_return"]
    assert all(m.complete and m.x.endpoint_error == 0 and m.y.endpoint_error == 0 for m in after)
    assert max(max(m.x.max_gap_ratio, m.y.max_gap_ratio) for m in after) <= 1.5


def test_stop_finishes_the_current_move_then_halts_and_start_resumes(backend, planned, clean,
                                                                    tmp_path):
    t_s = mid_arc1(clean)
    options = SimOptions(rows=1, backend=backend, stop_s=t_s, build_dir=tmp_path / "build")
    halted = simulate(planned.config, options, plan=planned)
    assert halted.record.stop_reason == "stopped" and not halted.plc_faults
    assert [m.name for m in halted.moves] == ["descent", "lift", "arc1"]
    assert halted.moves[-1].complete and halted.moves[-1].x.endpoint_error == 0
    resumed = simulate(planned.config, SimOptions(rows=1, backend=backend, stop_s=t_s,
                                                  resume_after_s=0.5, build_dir=tmp_path / "build"),
                       plan=planned)
    assert resumed.record.stop_reason == "done" and not resumed.plc_faults
    names = [m.name for m in resumed.moves]
    assert names == ["descent", "lift", "arc1", "arc1_return"]
    assert all(m.complete and m.x.endpoint_error == 0 and m.y.endpoint_error == 0 for m in resumed.moves)
    arc, back = resumed.moves[2], resumed.moves[3]
    # the halt (at least 0.5 s) sits between the arc and the rest of the row
    assert back.t_start_s - (arc.t_start_s + arc.duration_s) >= 0.5
