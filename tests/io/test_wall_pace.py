"""Wall pace end to end: the soft PLC as a Modbus master at real time against
the plant server, every move's duration within one poll period of its plan,
also when the plant's process stalls.

The plant server runs in a process of its own (forked, so that the test's
stalling service goes with it), as ``pickarm plant serve`` does in a
deployment, and the test stalls it: a plant descheduled for 60 ms in the
dwell before a lift, as a loaded machine does to it.  In a thread of the
test's process it shared the PLC's GIL: on a loaded machine the PLC's
catch-up scans and the plant's catch-up intervals then took the GIL from
each other, and a run could latch ``16#0204`` in the first descent with no
stall at all (docs/benchmarks.md).  Its clock then lags the
PLC's; before the moves' windows were put on the plant's clock
(:func:`runner.sim.run.on_plant_clock`) such a stall moved the
lift's first pulses out of its window (a move measured a stall's length off plan,
its start counted in the move before).

The tolerance, one poll period (10 ms), is the issue's target and is what
the design allows: the plant plays every section from the records' queued
Next registers, and a section is lost time only when the PLC's next record
comes after the queue ran dry, at most one poll late.  The shipped default
(auto -> blended) has ramp sections: the plant's pulse module plays each from
the section the record carries, open loop on its own clock (runner.io.ramp),
not the PLC's per-scan frequency, which a Count up to a poll old would make
wrong for a whole poll (docs/benchmarks.md: 9-56 ms early before).  The default plan's
shortest section with pulses lasts far longer than a poll, so on a loaded
machine a PLC stall shorter than that costs nothing; a longer one (hundreds
of ms) would fail this test, and a run that did would say so in its moves.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import pickle
import signal
import threading
import time
from dataclasses import dataclass

import pytest

from runner.io.service import PlantService

POLL_S = 0.010
#: A stall the PLC's own supervision lets pass: the lift's first section is
#: commanded while the plant stands, and a section may run 1.5 times its plan
#: before the PLC faults it (ERR_TIMEOUT; 150 ms did).
STALL_S = 0.06


class _StallingService(PlantService):
    """The plant service whose process stops once for ``stall_s`` when its
    clock reaches ``stall_at_s`` (the loop blocked: no interval, no record);
    with ``in_ramp``, at the first interval from then on in which its pulse
    module plays a ramp section (runner.io.ramp)."""

    def __init__(self, *a, stall_at_s: float | None, stall_s: float, in_ramp=False, **kw) -> None:
        super().__init__(*a, **kw)
        self.stall_at_s, self.stall_s, self.in_ramp = stall_at_s, stall_s, in_ramp
        self.stalled_in_ramp = False  # a ramp section was playing when the stall came

    def tick(self, now: float) -> None:
        if self.stall_at_s is not None and self.t >= self.stall_at_s:
            ramping = any(r.sec is not None and r.sec.is_ramp for r in self.ramps.values())
            if ramping or not self.in_ramp:
                self.stall_at_s = None
                self.stalled_in_ramp = ramping
                time.sleep(self.stall_s)
        super().tick(now)


@dataclass(frozen=True)
class _Served:
    """What the plant's process saw, sent back when it ends."""

    watchdog_trips: int
    unnumbered_rises: int
    y_switches: int  # switches Y's pulse module went on through by itself
    stall_at_s: float | None  # None: the stall happened (or none was asked for)
    stalled_in_ramp: bool


def _serve(service, record_path, ready, stop, done) -> None:
    """The plant server's process: serve until ``stop``, then put what it saw
    on ``done``."""
    from runner.io.serve import _wall
    from runner.io.server import PlantServer

    async def main() -> None:
        def session_end() -> None:
            record_path.write_bytes(pickle.dumps(service.plant.state()))

        server = PlantServer(service, "127.0.0.1", 0, session_end)
        await server.serve_forever(background=True)
        ready.put(server.listening_port())
        ticking = asyncio.Event()
        ticker = asyncio.create_task(_wall(service, ticking))
        try:
            while not stop.is_set():
                await asyncio.sleep(0.01)
        finally:
            ticking.set()
            ticker.cancel()
            await server.shutdown()

    asyncio.run(main())
    s = service.stats
    done.put(
        _Served(
            s.watchdog_trips,
            s.unnumbered_rises,
            service.ramps["Y"].switches,
            service.stall_at_s,
            service.stalled_in_ramp,
        )
    )


#: method -> (moves, the plant's time of a stall in the dwell before a move:
#: the plant stands when the move's first record comes)
JOBS = {"auto": (6, 6.68), "exact": (8, 7.30)}


def _wall_run(
    tmp_path, method: str, stall_at_s: float | None, stall_s: float = STALL_S, in_ramp=False
):
    from codegen.config import config_with, load_config
    from runner.io.transports import parse_io
    from runner.plant.gantry import Gantry
    from runner.sim.run import SimOptions, simulate

    config = load_config(None)  # the shipped default: auto -> blended, six moves
    if method != "auto":
        config = config_with(config, method=method)  # exact: the arc run's eight
    service = _StallingService(
        Gantry.from_config(config),
        float(config.plc.scan_time_s),
        "wall",
        watchdog_s=0.5,
        stall_at_s=stall_at_s,
        stall_s=stall_s,
        in_ramp=in_ramp,
    )
    record = tmp_path / "plant.record"
    fork = multiprocessing.get_context("fork")
    ready, done, stop = fork.Queue(), fork.Queue(), fork.Event()
    server = fork.Process(target=_serve, args=(service, record, ready, stop, done), daemon=True)
    server.start()
    served = None
    try:
        port = ready.get(timeout=30)
        spec = parse_io(f"modbus://127.0.0.1:{port}", "wall", poll_s=POLL_S, record=str(record))
        result = simulate(
            config,
            SimOptions(rows=2, backend="matiec", io=spec, build_dir=tmp_path / "build"),
        )
        stop.set()
        served = done.get(timeout=30)
    finally:
        stop.set()
        server.join(timeout=30)
        if server.is_alive() and server.pid is not None:  # never left behind, by its pid
            os.kill(server.pid, signal.SIGKILL)
            server.join()
    assert served is not None and server.exitcode == 0
    return result, served


def _assert_on_plan(result, service, method):
    why = ", ".join(
        f"{m.name} {m.row}: {m.duration_error_s * 1e3:+.1f} ms, starts {m.x.starts}/{m.y.starts}"
        for m in result.moves
    )
    why += f"; faults {result.plc_faults}, io {result.io}"
    assert result.record.stop_reason == "done" and not result.faulted, why
    assert service.watchdog_trips == 0 and service.unnumbered_rises == 0, why
    assert len(result.moves) == JOBS[method][0] and all(m.complete for m in result.moves), why
    for m in result.moves:
        assert abs(m.duration_error_s) <= POLL_S, why
        assert (m.x.starts, m.y.starts) == (m.x.planned_starts, m.y.planned_starts), why
    t = result.totals
    assert t.endpoint_error == {"x": 0, "y": 0} and t.max_endpoint_error == {"x": 0, "y": 0}, why


@pytest.mark.parametrize("method", list(JOBS))
def test_wall_pace_moves_keep_their_planned_durations(matiec, tmp_path, method):
    result, service = _wall_run(tmp_path, method, stall_at_s=None)
    _assert_on_plan(result, service, method)
    assert result.io["pace"] == "wall" and result.io["round_trips"] > 1000
    if method == "auto":  # the ramps were the plant's pulse module's
        assert service.y_switches > 0


@pytest.mark.parametrize("method", list(JOBS))
def test_a_stalled_plant_does_not_move_a_move_s_window(matiec, tmp_path, method):
    # exact, 7.30 s: the second descent has ended on the plant, the PLC's
    # gripper dwell runs, and the lift's record comes while the plant stands;
    # auto, 6.68 s: the first row's way back has ended, and the second row's
    # blended move out is commanded while the plant stands
    result, service = _wall_run(tmp_path, method, stall_at_s=JOBS[method][1])
    _assert_on_plan(result, service, method)
    # the stall happened: the plant's clock ended behind the wall's
    assert service.stall_at_s is None


def test_a_plant_stalled_mid_ramp_plays_the_ramp_on_its_own_clock(matiec, tmp_path):
    # from 8.50 s, in the second row's blended move out, at the first interval
    # of a ramp section; the pulse module's clock is the plant's, so it stands
    # with it
    result, service = _wall_run(tmp_path, "auto", stall_at_s=8.50, in_ramp=True)
    _assert_on_plan(result, service, "auto")
    assert service.stall_at_s is None and service.stalled_in_ramp


@pytest.fixture(autouse=True)
def _nothing_left():
    before = set(threading.enumerate())
    yield
    assert set(threading.enumerate()) - before == set()
    assert multiprocessing.active_children() == []
