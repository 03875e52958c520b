"""Property tests over random feasible geometries and limits."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from codegen.arc import circle_through
from codegen.config import config_with, load_config
from codegen.errors import PlanningError
from codegen.plan import plan
from codegen.pulses import round_half_away
from codegen.timelaw import trapezoid_profile

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])
BASE = load_config(None)


@st.composite
def configs(draw):
    drop1 = draw(st.floats(0.03, 0.4))
    drop2 = draw(st.floats(0.03, 0.4))
    rise_fraction = draw(st.floats(0.05, 0.5))   # of the shorter half-chord
    start_rpm = draw(st.floats(30.0, 200.0))
    overrides = {
        "geometry.tray_mouth_height_m": draw(st.floats(0.01, 0.1)),
        "geometry.drop1_x_m": drop1,
        "geometry.drop2_x_m": drop2,
        "geometry.arc_rise_m": rise_fraction * min(drop1, drop2) / 2,
        "motion.start_stop_speed_rpm": start_rpm,
        "motion.max_speed_rpm": start_rpm + draw(st.floats(50.0, 1000.0)),
        "motion.max_accel_m_s2": draw(st.floats(0.05, 1.0)),
        "drive.microstepping": draw(st.sampled_from([1, 2, 8])),
        "drive.lead_m": draw(st.sampled_from([0.005, 0.01, 0.02])),
        "planning.angular_step_deg": 0.25,
        "planning.sections": draw(st.integers(1, 40)),
        "planning.shape": draw(st.sampled_from(["constant", "ramp"])),
    }
    return config_with(BASE, overrides)


def feasible_plan(config):
    try:
        return plan(config)
    except PlanningError as exc:
        # the Y law of a steep arc may exceed the limits: the planner refuses it
        assume("Y speed" not in str(exc) and "Y acceleration" not in str(exc))
        raise


@SETTINGS
@given(configs())
def test_exact_sums_equal_the_displacement(config):
    p = feasible_plan(config)
    spm = config.steps_per_m
    g = config.geometry
    expected = {"lift": (0, g.tray_mouth_height_m), "arc1": (g.drop1_x_m, 0.0),
                "arc2": (g.drop2_x_m, 0.0), "descent": (0, -g.tray_mouth_height_m)}
    for move in p.tables.moves():
        dx, dy = expected[move.name]
        assert move.x.signed_total == int(round_half_away(dx * spm))
        assert move.y.signed_total == int(round_half_away(dy * spm))
        assert move.sections == config.planning.sections


@SETTINGS
@given(configs())
def test_no_section_exceeds_the_speed_or_the_acceleration(config):
    p = feasible_plan(config)
    spm = config.steps_per_m
    cap = config.max_speed_m_s * spm
    accel_hz = config.motion.max_accel_m_s2 * spm     # Hz per second
    for move in p.tables.moves():
        for axis in (move.x, move.y):
            previous = None
            for seg, dt in zip(axis.segments, move.durations_s):
                # rounding to whole pulses moves a section by at most one pulse
                assert max(seg.start_hz, seg.end_hz) <= cap + 1.0 / dt + 1e-9
                assert max(seg.start_hz, seg.end_hz) <= config.plc.max_pulse_hz
                assert min(seg.start_hz, seg.end_hz) >= 0.0
                # within a ramp: the law's chord slope, plus the rounding a pinned end absorbs
                assert abs(seg.end_hz - seg.start_hz) <= accel_hz * dt * (1 + 1e-9) + 2.0 / dt
                signed = (seg.pulses / dt) * (1 if seg.forward else -1)
                if previous is not None:
                    # mean speeds of adjacent sections differ by at most a_max * dt,
                    # plus two pulses of rounding
                    assert abs(signed - previous) <= accel_hz * dt + 2.0 / dt + 1e-6
                previous = signed


@SETTINGS
@given(configs())
def test_exact_pulses_stay_within_half_a_pulse_of_the_path(config):
    p = feasible_plan(config)
    spm = config.steps_per_m
    for t in p.trajectories():
        x = np.cumsum([s.x_dir * s.x_pulses for s in t.sections]) / spm
        y = np.cumsum([s.y_dir * s.y_pulses for s in t.sections]) / spm
        t_end = np.array([s.t_end_s for s in t.sections])
        assert np.max(np.abs(x - t.x_profile.position(t_end))) <= 0.5 / spm + 1e-12
        y_law = t.circle.upper_y(t.start[0] + t.x_profile.position(t_end)) - t.start[1]
        assert np.max(np.abs(y[:-1] - y_law[:-1]), initial=0.0) <= 0.5 / spm + 1e-12


@SETTINGS
@given(distance=st.floats(1e-4, 2.0), v0=st.floats(0.0, 0.5), dv=st.floats(1e-3, 2.0),
       accel=st.floats(1e-3, 10.0))
def test_time_law_is_continuous(distance, v0, dv, accel):
    p = trapezoid_profile(distance, v0, v0 + dv, accel)
    eps = 1e-9 * max(1.0, p.total_s)
    for t in (p.accel_s, p.accel_s + p.cruise_s):
        # across a phase change the law moves no more than its slope allows
        assert abs(p.position(t + eps) - p.position(t - eps)) <= 2 * eps * p.v_peak * (1 + 1e-6) + 1e-15
        assert abs(p.velocity(t + eps) - p.velocity(t - eps)) <= 2 * eps * accel * (1 + 1e-6) + 1e-15
    assert math.isclose(p.position(p.total_s), distance, rel_tol=1e-9)
    assert math.isclose(p.velocity(0.0), v0, abs_tol=1e-12)
    assert math.isclose(p.velocity(p.total_s), v0, abs_tol=1e-9 * (v0 + dv))
    t = np.linspace(0.0, p.total_s, 101)
    v = p.velocity(t)
    assert np.all(v >= v0 - 1e-12) and np.all(v <= v0 + dv + 1e-12)
    assert np.all(np.diff(p.position(t)) >= -1e-15)


@SETTINGS
@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=3, max_size=3))
def test_circle_passes_through_any_three_points(points):
    p1, p2, p3 = points
    area = abs((p2[0] - p1[0]) * (p3[1] - p1[1]) - (p3[0] - p1[0]) * (p2[1] - p1[1]))
    assume(area > 1e-3)
    c = circle_through(p1, p2, p3)
    for p in points:
        assert math.isclose(math.dist(p, c.center), c.radius, rel_tol=1e-9)
