"""The report's JSON writer (runner.sim.report.json_text) gives the text of
``json.dumps(obj, indent=2, allow_nan=False)`` exactly, and refuses what it refuses."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runner.sim.report import json_text

SCALARS = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text()
)
KEYS = st.text() | st.integers() | st.floats(allow_nan=False, allow_infinity=False) | st.booleans()
VALUES = st.recursive(
    SCALARS,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.tuples(inner, inner)
        | st.dictionaries(KEYS, inner, max_size=4)
    ),
    max_leaves=40,
)


@settings(max_examples=400, deadline=None)
@given(VALUES)
def test_the_text_of_json_dumps_with_an_indent(value):
    assert json_text(value) == json.dumps(value, indent=2, allow_nan=False)


def test_the_shapes_a_report_has():
    report = {
        "backend": "matiec",
        "moves": [{"x": {"pulses": 0, "max_drift_s": 4.9e-07}, "table8": None}, {}],
        "faults": [],
        "unicode": '\u00b5s \u2013 \x00\n"',
        "nested": [[], [[1, -0.0]], {"a": {}}],
        "big": 2**70,
    }
    assert json_text(report) == json.dumps(report, indent=2, allow_nan=False)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, [1.0, math.nan], {math.nan: 1}])
def test_a_non_finite_number_is_refused(bad):
    with pytest.raises(ValueError):
        json.dumps(bad, allow_nan=False)
    with pytest.raises(ValueError):
        json_text(bad)


@pytest.mark.parametrize("bad", [{1, 2}, object(), {(1, 2): 3}, b"bytes"])
def test_what_json_has_no_form_for_is_refused(bad):
    with pytest.raises(TypeError):
        json.dumps(bad)
    with pytest.raises(TypeError):
        json_text(bad)
