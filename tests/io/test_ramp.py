"""The network plant's pulse module plays a section's ramp open loop at wall
pace (runner.io.ramp): the planned pulse count at the planned end, every
pulse on the ramp's position law, the count the integral of the frequencies
it played, a switch into the queued ramp without waiting for a record, and
in lockstep the PLC's own frequency passed straight through."""

from __future__ import annotations

import math

import pytest

from codegen.config import load_config
from runner.io import modbus_map as mm
from runner.io.ramp import AxisRamp, Section, interval_hz, law_hz, law_pulses
from runner.io.service import PlantService
from runner.plant.gantry import Gantry

DT = 0.001
#: a ramp up and a ramp down to a stop; the pulses are not (Fs + Fe) D / 2, as
#: a table's rounding leaves them, so the law's scaling is exercised
UP = {"pulses": 620, "from_hz": 400.0, "to_hz": 2600.0, "dur_s": 0.4117}
DOWN = {"pulses": 333, "from_hz": 2600.0, "to_hz": 0.0, "dur_s": 0.2563}


def _service(pace="wall"):
    return PlantService(Gantry.from_config(load_config(None)), DT, pace, watchdog_s=None)


def _record(exchange, preset, now, nxt=None, freq=None, start=1):
    """A Y record with section ``now`` playing and ``nxt`` queued; ``freq`` is
    the PLC's per-scan frequency (a deliberately wrong one by default, which
    wall pace must not play)."""
    values = {
        "Exchange": exchange,
        "YStartSeq": start,
        "YEnable": True,
        "YDir": True,
        "YFreq": 7.0 if freq is None else freq,
        "YPreset": preset,
        "YFromHz": now["from_hz"],
        "YToHz": now["to_hz"],
        "YSectionUs": round(now["dur_s"] * 1e6),
        "YSectionPulses": now["pulses"],
    }
    if nxt is not None:
        values.update(
            YNextValid=True,
            YNextDir=True,
            YNextCount=nxt["pulses"],
            YNextFreq=nxt["from_hz"],
            YNextFromHz=nxt["from_hz"],
            YNextToHz=nxt["to_hz"],
            YNextUs=round(nxt["dur_s"] * 1e6),
        )
    return mm.encode(mm.COMMAND, values)


def _count(s):
    return mm.decode(mm.STATUS, s.status)["YCount"]


def _pulse_times(s):
    return [float(t) for t in s.plant.state().y.log.pulse_times()[0]]


def test_the_law_ends_on_the_planned_pulses_and_is_the_scaled_linear_ramp():
    sec = Section(0, **UP, forward=True)
    assert law_pulses(sec, 0.0) == 0.0 and law_pulses(sec, sec.dur_s) == pytest.approx(
        620, abs=1e-9
    )
    scale = 2 * UP["pulses"] / (UP["dur_s"] * (UP["from_hz"] + UP["to_hz"]))
    assert law_hz(sec, 0.0) == pytest.approx(scale * 400.0)
    assert law_hz(sec, sec.dur_s) == pytest.approx(scale * 2600.0)
    # the frequency is the law's derivative (central difference)
    h = 1e-6
    for tau in (0.01, 0.2, 0.4):
        slope = (law_pulses(sec, tau + h) - law_pulses(sec, tau - h)) / (2 * h)
        assert slope == pytest.approx(law_hz(sec, tau), rel=1e-6)
    # and the interval frequencies integrate to the section's pulses
    total, k = 0.0, 0
    while sec.tau_s < sec.dur_s:
        total += interval_hz(sec, DT) * (min(sec.tau_s + DT, sec.dur_s) - sec.tau_s)
        sec.tau_s += DT
        k += 1
    assert total == pytest.approx(620, abs=1e-9) and k == math.ceil(UP["dur_s"] / DT)


def test_wall_pace_plays_the_ramp_open_loop_on_its_planned_law():
    s = _service()
    assert s.take(_record(1, UP["pulses"], UP), now=0.0) is None  # the only record
    sec = Section(0, **UP, forward=True)
    for k in range(500):
        s.tick(k * DT)
        t = (k + 1) * DT
        # the count follows the law within a pulse at every interval's end
        assert abs(_count(s) - law_pulses(sec, t)) <= 1.0, t
    assert _count(s) == UP["pulses"]
    times = _pulse_times(s)
    assert len(times) == UP["pulses"]
    assert abs(times[-1] - UP["dur_s"]) < DT  # the last pulse at the planned end
    # the frequencies it played: pulse k near the law's instant of pulse k
    # (the law's mean over each interval; well within one period of the ramp's start)
    for k in (1, 10, 100, 300, 619, 620):
        t_plan = _law_instant(sec, k)
        assert abs(times[k - 1] - t_plan) < 0.25 / law_hz(sec, t_plan), k
    # the periods it played are the law's, at the slow end and the fast end
    for k in (1, 2, 300, 618, 619):
        plan = _law_instant(sec, k + 1) - _law_instant(sec, k)
        assert times[k] - times[k - 1] == pytest.approx(plan, rel=0.01), k
    assert 1 / (times[1] - times[0]) < 430 and 1 / (times[-1] - times[-2]) > 2550


def test_a_switch_goes_on_into_the_queued_ramp_without_a_record():
    s = _service()
    s.take(_record(1, UP["pulses"], UP, nxt=DOWN), now=0.0)
    end = UP["dur_s"] + DOWN["dur_s"]
    k = 0
    while k * DT < UP["dur_s"] + 0.030:  # the PLC's record naming the switch comes 30 ms late
        s.tick(k * DT)
        k += 1
    assert s.ramps["Y"].own and s.ramps["Y"].switches == 1
    s.take(_record(2, UP["pulses"] + DOWN["pulses"], DOWN), now=k * DT)
    s.tick(k * DT)
    k += 1
    # the record names the section played: its clock goes on, it is not restarted
    assert not s.ramps["Y"].own and s.ramps["Y"].sec.tau_s == pytest.approx(0.031, abs=DT)
    while k * DT < end + 0.05:
        s.tick(k * DT)
        k += 1
    times = _pulse_times(s)
    assert _count(s) == len(times) == UP["pulses"] + DOWN["pulses"]
    # the ramp down to 0 Hz ends on its last pulse at its planned end
    assert abs(times[-1] - end) < DT
    down = Section(0, **DOWN, forward=True)
    for k in (1, 50, 200, 320):
        t_plan = UP["dur_s"] + _law_instant(down, k)
        assert abs(times[UP["pulses"] + k - 1] - t_plan) < 0.25 / law_hz(down, t_plan - UP["dur_s"])


def test_lockstep_plays_the_plc_s_frequency_straight_through():
    s = _service("lockstep")
    for k in range(100):
        assert s.take(_record(k + 1, UP["pulses"], UP, freq=1000.0)) is None
    assert _count(s) == 100  # 1 kHz for 0.1 s, not the ramp
    assert s.ramps["Y"].sec is None


def test_an_axis_ramp_without_sections_passes_the_record_through():
    ramp = AxisRamp("Y")
    rec = {"YEnable": True, "YPreset": 10, "YSectionPulses": 0, "YFreq": 5.0}
    assert ramp.registers(rec, 1, 0, DT) is rec


def _law_instant(sec: Section, k: int) -> float:
    """The instant of pulse ``k`` on the law, by bisection."""
    lo, hi = 0.0, sec.dur_s
    for _ in range(60):
        mid = (lo + hi) / 2
        if law_pulses(sec, mid) < k:
            lo = mid
        else:
            hi = mid
    return hi
