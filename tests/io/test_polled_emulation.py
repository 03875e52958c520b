"""The polled exchange emulated in process (tests/io/polled.py: one record and
one status every N scans, the plant's clock the scan count): the shipped
default job (auto -> blended, its ramp sections played by the plant's pulse
module) and the exact job keep every move within one poll period of its plan
at N = 1, 10 and 20 (at N = 20 within 10 ms, half a poll).  Deterministic, so it pins what the wall-pace tests over
the network show on a loaded machine (docs/benchmarks.md)."""

from __future__ import annotations

import pytest
from polled import polled_run

from codegen.config import config_with, load_config

DT = 0.001


@pytest.mark.parametrize("method,n", [("auto", 1), ("auto", 10), ("auto", 20), ("exact", 10)])
def test_every_move_within_one_poll_of_its_plan(matiec, tmp_path, monkeypatch, method, n):
    config = load_config(None)
    if method != "auto":
        config = config_with(config, method=method)
    result, plant = polled_run(config, n, tmp_path, monkeypatch)
    why = ", ".join(f"{m.name} {m.row}: {m.duration_error_s * 1e3:+.2f} ms" for m in result.moves)
    assert result.record.stop_reason == "done" and not result.faulted, why
    assert len(result.moves) == (6 if method == "auto" else 8) and all(
        m.complete for m in result.moves
    )
    for m in result.moves:
        # one poll period, and never more than the 10 ms
        assert abs(m.duration_error_s) <= min(n * DT, 0.010) + 1e-9, why
        assert (m.x.starts, m.y.starts) == (m.x.planned_starts, m.y.planned_starts), why
    assert result.totals.endpoint_error == {"x": 0, "y": 0}
    assert plant.records == -(-result.record.scans // n)
    if method == "auto":  # the blended job's ramps were the module's
        assert plant.service.ramps["Y"].switches > 0
