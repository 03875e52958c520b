"""The embedded engine's program alone, replayed on a full tray's recorded inputs.

``python bench/engine_replay.py record TRACE [--rows N]`` runs a simulation on
the Python loop and keeps, of every scan, the PLC time and the values of the
PROGRAM's inputs as the program saw them.

``python bench/engine_replay.py time TRACE [--scans N]`` runs this checkout's
compiled program on those inputs, nothing else (no plant, no image, no
recorder), and prints the CPU microseconds a scan: the program's own cost,
to compare two checkouts' compilers on the same scans (run it in each).

``python bench/engine_replay.py digest TRACE OUT [--every K]`` writes a digest
of the instance after every scan (the PROGRAM's own scalars, and every K-th
scan the whole instance, every FB and table); two checkouts' digests of one
trace are equal exactly when their compiled programs agreed scan by scan:
``python bench/engine_replay.py compare OUT_A OUT_B``.

``--checkout DIR`` (before the sub-command) runs another checkout's compiler
(its ``runner`` imported instead of this one's), such as the commit before in
a clone of its own.
"""

from __future__ import annotations

import argparse
import hashlib
import pickle
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def snapshot(obj):
    """Every value under an instance, as nested tuples."""
    if isinstance(obj, list):
        return tuple(snapshot(v) for v in obj)
    slots = getattr(type(obj), "__slots__", None)
    if slots is not None:
        return tuple(snapshot(getattr(obj, n)) for n in slots)
    return obj


def record(trace: Path, rows: int) -> None:
    import runner.sim.run as sim
    from codegen.config import load_config
    from runner.backends import select_backend
    from runner.backends.engine.backend import EngineBackend
    from runner.sim.sim_plan import sim_plan_for

    config = load_config(None)
    backend = select_backend("engine")
    assert isinstance(backend, EngineBackend)
    backend.choose_program("python")  # what is recorded and replayed is the Python program
    scans: list[tuple[int, tuple]] = []
    sources: list[str] = []
    inputs: list[str] = []
    load, scan = backend.load, backend.scan

    def recording_load(paths, dt) -> None:
        sources.extend(str(p) for p in paths)
        load(paths, dt)
        io = backend._loaded().io
        inputs.extend(n.upper() for n, p in io.items() if p.direction == "input")

    def recording_scan() -> None:
        s = backend._loaded().instance
        scans.append((backend.scans * backend.tick_ns, tuple(getattr(s, n) for n in inputs)))
        scan()

    backend.load, backend.scan = recording_load, recording_scan  # type: ignore[method-assign,assignment]
    options = sim.SimOptions(rows=rows, build_dir=Path("build") / "sim", loop="python")
    sim.simulate(config, options, backend=backend, sim_plan=sim_plan_for(config))
    with open(trace, "wb") as fh:
        pickle.dump({"sources": sources, "inputs": inputs, "scans": scans}, fh)
    print(f"recorded {len(scans)} scans", file=sys.stderr)


def _program(trace: Path):
    from runner.backends.engine.backend import compiled_module
    from runner.backends.engine.module import instantiate

    with open(trace, "rb") as fh:
        data = pickle.load(fh)
    record_, _, _ = compiled_module([Path(s) for s in data["sources"]])
    program = instantiate(record_)
    namespace: dict = {}
    targets = "".join(f"s.{n}, " for n in data["inputs"])
    exec(f"def apply(s, values):\n    {targets}= values\n", namespace)
    return program, namespace["apply"], data["scans"]


def replay_time(trace: Path, scans: int | None) -> None:
    from runner.backends.engine.values import NS

    program, apply, recorded = _program(trace)
    recorded = recorded[:scans] if scans is not None else recorded
    s, body, clock = program.instance, program.body, program.clock
    c0 = time.process_time()
    for ns, values in recorded:
        apply(s, values)
        clock.now = divmod(ns, NS)
        body(s)
    cpu = time.process_time() - c0
    print(f"{len(recorded)} scans: {cpu / max(1, len(recorded)) * 1e6:.2f} CPU us a scan")


def digest(trace: Path, out: Path, every: int) -> None:
    from runner.backends.engine.values import NS

    program, apply, recorded = _program(trace)
    s, body, clock = program.instance, program.body, program.clock
    own = [n for n in type(s).__slots__ if not hasattr(getattr(s, n), "__slots__")]
    digests = []
    for i, (ns, values) in enumerate(recorded):
        apply(s, values)
        clock.now = divmod(ns, NS)
        body(s)
        state = snapshot(s) if i % every == 0 else tuple(getattr(s, n) for n in own)
        digests.append(hashlib.blake2b(repr(state).encode(), digest_size=12).digest())
    digests.append(repr(snapshot(s)).encode())
    with open(out, "wb") as fh:
        pickle.dump(digests, fh)


def compare(a: Path, b: Path) -> int:
    with open(a, "rb") as fa, open(b, "rb") as fb:
        da, db = pickle.load(fa), pickle.load(fb)
    differ = [i for i, (x, y) in enumerate(zip(da, db, strict=False)) if x != y]
    print(f"{len(da) - 1} and {len(db) - 1} scans; differing after scans: {differ[:10]}")
    return 1 if differ or len(da) != len(db) else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkout", type=Path, default=REPO)
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("record")
    p.add_argument("trace", type=Path)
    p.add_argument("--rows", type=int, default=16)
    p = sub.add_parser("time")
    p.add_argument("trace", type=Path)
    p.add_argument("--scans", type=int)
    p = sub.add_parser("digest")
    p.add_argument("trace", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--every", type=int, default=100)
    p = sub.add_parser("compare")
    p.add_argument("a", type=Path)
    p.add_argument("b", type=Path)
    args = parser.parse_args(argv)
    sys.path.insert(0, str(args.checkout.resolve()))
    if args.what == "record":
        record(args.trace, args.rows)
    elif args.what == "time":
        replay_time(args.trace, args.scans)
    elif args.what == "digest":
        digest(args.trace, args.out, args.every)
    else:
        return compare(args.a, args.b)
    return 0


if __name__ == "__main__":
    sys.exit(main())
