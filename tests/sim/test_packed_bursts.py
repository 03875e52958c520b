"""The C gantry's bursts kept as C lays them out (runner.csim.PackedBursts):
the same sequence as the Python gantry's list, and the same metrics.

The C twin hands its pulse logs over in one copy of its packed records; the
metrics read columns of them and the path kernels the bytes themselves.
Everything must equal what the list of ``[t_first, period, n, step]`` gives.
"""

from __future__ import annotations

import copy
import pickle
import random
import struct
from itertools import chain

import pytest

from runner.csim import BURST, PackedBursts
from runner.plant.records import PulseTrainLog
from runner.sim import path_kernel
from runner.sim.pulse_accounting import AxisPulses

BURSTS = [[0.5, 0.001, 3, 1], [0.51, 0.002, 0, 0], [0.52, 0.0005, 7, -1], [1.0, 0.25, 1, 0]]


def packed(bursts: list[list]) -> PackedBursts:
    return PackedBursts(b"".join(BURST.pack(*b) for b in bursts))


def packed_log(log: PulseTrainLog) -> PulseTrainLog:
    return PulseTrainLog(packed(log.bursts), list(log.starts), list(log.switches))  # type: ignore[arg-type]  # as the C gantry gives it


# tests/sim/test_metrics_kernel.py runs its synthetic runs' metrics on packed logs too


def test_a_sequence_equal_to_the_list():
    p = packed(BURSTS)
    assert len(p) == 4 and p == BURSTS and p == packed(BURSTS)
    assert BURSTS == p  # noqa: SIM300 (the list first: its == hands over to PackedBursts)
    assert p != BURSTS[:3] and p != packed(BURSTS[:3])
    assert list(p) == BURSTS and [type(v) for v in p[2]] == [float, float, int, int]
    assert p[0] == BURSTS[0] and p[-1] == BURSTS[-1] and p[1:3] == BURSTS[1:3]
    assert p[::-2] == BURSTS[::-2]
    with pytest.raises(IndexError):
        p[4]
    with pytest.raises(IndexError):
        p[-5]
    assert p + BURSTS[:1] == BURSTS + BURSTS[:1] and BURSTS[:1] + p == BURSTS[:1] + BURSTS
    assert repr(p) == repr(BURSTS)
    assert pickle.loads(pickle.dumps(p)) == p and copy.deepcopy(p) == p  # a state is pickled
    assert [p.column(k).tolist() for k in range(4)] == [list(c) for c in zip(*BURSTS)]
    assert PackedBursts() == [] and len(PackedBursts()) == 0
    assert PackedBursts().column(3).tolist() == []
    with pytest.raises(ValueError):
        PackedBursts(b"\0" * (BURST.size + 1))
    with pytest.raises(TypeError):
        hash(p)


def test_the_index_of_packed_bursts_equals_the_lists():
    for start in (0, -7, 123):
        a = AxisPulses.from_log(PulseTrainLog(list(map(list, BURSTS))), start)
        b = AxisPulses.from_log(packed_log(PulseTrainLog(list(map(list, BURSTS)))), start)
        for name in ("firsts", "cum", "pos", "steps", "starts"):  # cum, pos: C's int64 arrays
            assert list(getattr(a, name)) == list(getattr(b, name)), name
            assert [type(v) for v in getattr(a, name)] == [type(v) for v in getattr(b, name)]


def test_the_sums_in_c_equal_the_python_sums():
    rng = random.Random(7)
    bursts = [[i * 0.01, 0.001, rng.randint(0, 9), rng.choice((1, -1, 0))] for i in range(500)]
    for start in (0, 41, -1_000_000):
        a = AxisPulses.from_log(PulseTrainLog(bursts), start)
        cum, pos = packed(bursts).sums(start)
        assert list(cum) == a.cum and list(pos) == a.pos and len(cum) == len(bursts) + 1
    assert [list(v) for v in PackedBursts().sums(5)] == [[0], [5]]


def test_the_kernel_reads_the_packed_bytes_as_it_would_pack_the_list():
    p = packed(BURSTS)
    a = AxisPulses.from_log(PulseTrainLog(list(map(list, BURSTS))), 0)
    b = AxisPulses.from_log(PulseTrainLog(p), 0)
    assert path_kernel.packed_bursts(b) is p.packed  # no copy
    assert (
        path_kernel.packed_bursts(a)
        == p.packed
        == struct.pack("=" + "ddqq" * 4, *chain.from_iterable(BURSTS))
    )
