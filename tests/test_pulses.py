"""Pulse tables: eq. 20-21 as printed (Table 7) and the exact method."""

from __future__ import annotations

import math

import numpy as np
import pytest

from codegen.errors import PlanningError
from codegen.pulses import (STILL, AxisLaw, check_frequencies, exact_move_table, paper_move_table,
                            paper_sections, pulse_frequency, ramp_frequencies, round_half_away,
                            whole_pulse_positions)
from codegen.sections import (midpoint_speeds, section_boundaries, section_durations,
                              section_midpoints)
from codegen.timelaw import trapezoid_profile

SPM = 20000.0          # 200 pulses per revolution, 10 mm lead
DT = 0.18444
TABLE6_X = [0.025892, 0.044336, 0.06278, 0.081224, 0.099668,
            0.099668, 0.081224, 0.06278, 0.044336, 0.025892]
TABLE7_X_HZ = [512.84, 886.72, 1255.6, 1624.5, 1993.4, 1993.4, 1624.5, 1255.6, 886.72, 512.84]
TABLE7_X_D = [95.5, 163.5, 231.6, 299.6, 367.6, 367.6, 299.6, 231.6, 163.5, 95.5]


@pytest.fixture(scope="module")
def x1():
    return trapezoid_profile(0.115, 1 / 60, 0.1, 0.1)


def lift_law(profile) -> AxisLaw:
    return AxisLaw(profile.position, profile.velocity, profile.distance)


def test_table6_midpoints_and_x_speeds(x1):
    mids = section_midpoints(x1.total_s, 10)
    assert mids[0] == pytest.approx(0.09222, abs=5e-6)
    assert mids[-1] == pytest.approx(1.75218, abs=5e-5)
    # the paper's v0 of 0.01667 (for 0.0166667) shifts its speeds by 3.3e-6
    assert midpoint_speeds(x1.velocity, x1.total_s, 10) == pytest.approx(TABLE6_X, abs=5e-6)


def test_eq20_frequency():
    assert pulse_frequency(0.1, SPM) == pytest.approx(2000.0)
    assert pulse_frequency(-0.0040999, SPM) == pytest.approx(-81.998)


def test_table7_x_from_table6():
    rows = paper_sections(np.array(TABLE6_X), np.zeros(10), np.arange(11) * DT, SPM)
    freqs = [r.x_freq_hz for r in rows]
    # Table 7's first frequency 512.84 is a slip for 517.84 = 0.025892 x 20000 (and its
    # pulse count 95.5 = 517.84 x 0.18444 agrees with 517.84, not with 512.84)
    assert freqs[0] == pytest.approx(517.84, abs=1e-6)
    assert abs(freqs[0] - TABLE7_X_HZ[0]) == pytest.approx(5.0, abs=1e-6)
    assert TABLE7_X_D[0] == pytest.approx(517.84 * DT, abs=0.05)
    assert abs(TABLE7_X_D[0] - 512.84 * DT) > 0.5
    assert freqs[1:-1] == pytest.approx(TABLE7_X_HZ[1:-1], abs=0.05)
    assert freqs[-1] == pytest.approx(517.84, abs=1e-6)         # the same slip, mirrored
    # eq. 21; 367.655 is printed 367.6 (truncated, not rounded), hence 0.06
    assert [r.x_pulses for r in rows] == pytest.approx(TABLE7_X_D, abs=0.06)


def test_paper_x_column_overshoots(x1):
    """Midpoint sampling overestimates the sections that straddle the kink at
    0.8333 s: the X column sums to about 2316 for a move of 2300 pulses."""
    b = section_boundaries(x1.total_s, 10)
    rows = paper_sections(midpoint_speeds(x1.velocity, x1.total_s, 10), np.zeros(10), b, SPM)
    total = sum(r.x_pulses for r in rows)
    assert total == pytest.approx(sum(TABLE7_X_D), abs=0.5)
    assert total - 0.115 * SPM > 15
    table = paper_move_table("arc1", rows)
    assert table.x.signed_total != 2300                          # rounded D by D, still off


def test_round_half_away_is_symmetric():
    values = np.array([-2.5, -1.5, -0.5, 0.5, 1.5, 2.5, 0.49, -0.49])
    assert list(round_half_away(values)) == [-3, -2, -1, 1, 2, 3, 0, 0]


@pytest.mark.parametrize("n", [1, 3, 10, 37])
def test_exact_lift_sums_and_stays_within_a_pulse(n):
    p = trapezoid_profile(0.042, 1 / 60, 0.1, 0.1)
    b = section_boundaries(p.total_s, n)
    table = exact_move_table("lift", STILL, lift_law(p), section_durations(p.total_s, n), SPM,
                             "constant")
    assert table.y.signed_total == 840 and table.x.signed_total == 0
    assert all(s.pulses == 0 for s in table.x.segments)
    cumulative = np.cumsum([s.signed_pulses for s in table.y.segments])
    assert np.max(np.abs(cumulative - p.position(b[1:]) * SPM)) <= 0.5 + 1e-9
    for seg, dt in zip(table.y.segments, table.durations_s):
        assert seg.start_hz == seg.end_hz == pytest.approx(seg.pulses / dt)


def test_endpoint_is_forced_and_reported():
    p = trapezoid_profile(0.10003, 1 / 60, 0.1, 0.1)   # 2000.6 pulses: not whole
    law = lift_law(p)
    positions = whole_pulse_positions(law, section_boundaries(p.total_s, 4), SPM)
    assert positions[0] == 0 and positions[-1] == 2001
    table = exact_move_table("m", law, STILL, section_durations(p.total_s, 4), SPM, "constant")
    assert table.meta["x_endpoint_error_m"] == pytest.approx(2001 / SPM - 0.10003)


def test_ramp_sections_keep_the_pulse_counts_and_the_cap():
    p = trapezoid_profile(0.115, 1 / 60, 0.1, 0.1)
    cap = 0.1 * SPM
    table = exact_move_table("arc", lift_law(p), STILL, section_durations(p.total_s, 10), SPM,
                             "ramp", cap)
    assert table.x.signed_total == 2300
    for seg, dt in zip(table.x.segments, table.durations_s):
        assert (seg.start_hz + seg.end_hz) / 2 * dt == pytest.approx(seg.pulses, rel=1e-12)
        assert 0 <= min(seg.start_hz, seg.end_hz)
        assert max(seg.start_hz, seg.end_hz) <= cap + 1 / dt + 1e-9
    first, last = table.x.segments[0], table.x.segments[-1]
    assert first.end_hz > first.start_hz                     # accelerating: a rising ramp
    # the move starts and stops at exactly the start-stop frequency
    assert first.start_hz == pytest.approx(p.v0 * SPM, rel=1e-12)
    assert last.end_hz == pytest.approx(p.v0 * SPM, rel=1e-12)
    for seg, dt in zip(table.x.segments[1:-1], table.durations_s[1:-1]):
        assert abs(seg.end_hz - seg.start_hz) <= 0.1 * SPM * dt * (1 + 1e-12)


def test_ramp_frequencies_pinning():
    assert ramp_frequencies(100.0, 200.0, 150.0, 1000.0) == pytest.approx((100.0, 200.0))
    assert ramp_frequencies(100.0, 200.0, 160.0, 1000.0) == pytest.approx((110.0, 210.0))
    fs, fe = ramp_frequencies(900.0, 1000.0, 990.0, 1000.0)   # shifted end would pass the cap
    assert fe == 1000.0 and (fs + fe) / 2 == pytest.approx(990.0)
    fs, fe = ramp_frequencies(0.0, 100.0, 20.0, 1000.0)       # shifted start would go negative
    assert fs == 0.0 and (fs + fe) / 2 == pytest.approx(20.0)
    assert ramp_frequencies(990.0, 1000.0, 1001.0, 1000.0) == (1001.0, 1001.0)
    assert ramp_frequencies(100.0, 200.0, 160.0, 1000.0, pin="start") == (100.0, 220.0)
    assert ramp_frequencies(200.0, 100.0, 160.0, 1000.0, pin="end") == (220.0, 100.0)


def test_reversing_section_is_played_flat():
    """A Y law that rises and falls within one section (as Y does at the apex)."""
    law = AxisLaw(lambda t: 0.01 * np.sin(np.pi * np.asarray(t)),
                  lambda t: 0.01 * np.pi * np.cos(np.pi * np.asarray(t)), 0.0)
    table = exact_move_table("m", STILL, law, (0.4, 0.2, 0.4), SPM, "ramp", 1e6)
    middle = table.y.segments[1]
    assert middle.start_hz == middle.end_hz
    assert table.y.signed_total == 0


def test_frequency_check_names_the_limit():
    p = trapezoid_profile(0.115, 1 / 60, 0.1, 0.1)
    table = exact_move_table("arc1", lift_law(p), STILL, section_durations(p.total_s, 10), SPM,
                             "constant")
    check_frequencies(table, 100000.0)
    with pytest.raises(PlanningError, match="plc.max_pulse_hz"):
        check_frequencies(table, 1500.0)


def test_bad_durations_are_refused():
    with pytest.raises(PlanningError, match="durations"):
        exact_move_table("m", STILL, STILL, (), SPM, "constant")
    with pytest.raises(PlanningError, match="durations"):
        exact_move_table("m", STILL, STILL, (0.1, math.nan), SPM, "constant")


def test_sections_refuse_fewer_than_one():
    with pytest.raises(PlanningError, match="at least one section"):
        section_boundaries(1.0, 0)
