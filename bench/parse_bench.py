"""The cold parse of ``plc/`` for the embedded engine, A against B, paired.

Each run is a whole process (``runner.backends.engine.parse.parse_files`` on
the hand-written sources of ``plc/``, as ``pickarm prepare`` parses them) on an
empty cache of its own; A and B are two source trees run by this interpreter
(the same blark and lark), in turn A B A B ..., after one unmeasured run of
each (Python's bytecode).  Wall time from start to exit; CPU time is the
operating system's accounting of the finished process and its pool workers.
Prints each pair and the medians, the ratio A/B the median of the pairs'.

    .venv/bin/python bench/parse_bench.py --a . --b /path/to/main --pairs 3
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

from benchdoc import run_process

CODE = """
from runner import PLC_DIR
from runner.backends.engine import parse
from runner.backends.engine.backend import read_sources
from runner.cli.prepare import hand_written_sources

_, files = read_sources(hand_written_sources(PLC_DIR))
parse.parse_files(files)
print(sum(len(text) for _, text in files))
"""


def run_once(tree: Path) -> tuple[float, float, int]:
    """(wall s, CPU s, characters parsed) of one cold parse in ``tree``."""
    with tempfile.TemporaryDirectory() as home:
        env = dict(os.environ, PYTHONPATH=str(tree), XDG_CACHE_HOME=home)
        done = run_process([sys.executable, "-c", CODE], cwd=tree, env=env)
    return done.wall_s, done.cpu_s, int(done.stdout.split()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--a", type=Path, required=True, help="source tree A")
    parser.add_argument("--b", type=Path, required=True, help="source tree B")
    parser.add_argument("--pairs", type=int, default=3)
    args = parser.parse_args(argv)
    a, b = args.a.resolve(), args.b.resolve()
    run_once(a), run_once(b)  # bytecode written, not measured
    pairs = []
    for k in range(args.pairs):
        ra, rb = run_once(a), run_once(b)
        pairs.append((ra, rb))
        print(
            f"pair {k + 1}: A wall {ra[0]:.2f} s CPU {ra[1]:.2f} s | "
            f"B wall {rb[0]:.2f} s CPU {rb[1]:.2f} s ({ra[2]} characters)",
            flush=True,
        )
    for i, what in ((0, "wall s"), (1, "CPU s")):
        ma = statistics.median(p[0][i] for p in pairs)
        mb = statistics.median(p[1][i] for p in pairs)
        ratios = sorted(p[0][i] / p[1][i] for p in pairs)
        print(
            f"{what}: A {ma:.2f}, B {mb:.2f}, A/B {statistics.median(ratios):.3f} "
            f"({ratios[0]:.3f}-{ratios[-1]:.3f})"
        )
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
