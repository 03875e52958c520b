"""First-run benchmark: what a new checkout pays once, and what it pays later.

Measured as whole processes (wall time from start to exit, medians of a few
runs), A and B run in turn and their ratio taken pair by pair, so that a
machine whose speed drifts still gives a fair ratio:

* a cold ``pickarm prepare`` (the parse of ``plc/`` for the embedded engine,
  the C plant built, the shipped configuration planned, its engine program
  compiled and built) with one parse process per core against ``--jobs 1``
  (this process alone), each on an empty cache, and ``pickarm prepare`` on a
  warm one;
* the first ``pickarm simulate`` of a checkout whose parse cache ``make venv``
  filled (plan cache empty) against one whose parse cache is empty too;
* ``--stages``: one cold parse split into its parts, in one process: importing
  blark, building its Earley parser, lark's parse of each declaration, blark's
  transform of each file, pickling;
* ``--fresh-clone [--baseline REV]``: in clones of this repository in a
  temporary directory (IEC2C unset, no cache): ``make venv``, the first and the
  second ``pickarm simulate``, and ``make run`` from nothing; for HEAD and, with
  ``--baseline``, for REV, in turn.  pip downloads the pinned packages, so this
  needs the network and a few minutes.

Results go into docs/benchmarks.md between ``<!-- first-run-bench:start -->``
and ``<!-- first-run-bench:end -->``.  Not part of ``make bench``: it takes
minutes, and the network with ``--fresh-clone``; the figures in the docs come
from ``first_run_bench.py --runs 3 --stages --fresh-clone --baseline ad751c7``.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import (  # noqa: E402
    bench_main,
    cpu_model,
    pickarm_command,
    run_process,
    timed_runs,
)

START = "<!-- first-run-bench:start -->"
END = "<!-- first-run-bench:end -->"
RUNS = 5


def clean_env(**extra: str) -> dict[str, str]:
    """An ordinary user's environment: bytecode caching on, no matiec (the
    engine is what a fresh machine runs), no cache location of ours."""
    env = dict(os.environ)
    for name in ("PYTHONDONTWRITEBYTECODE", "IEC2C", "MATIEC_LIB", "XDG_CACHE_HOME"):
        env.pop(name, None)
    env.update(extra)
    return env


def timed(cmd: list[str], env: dict, cwd: Path = REPO) -> float:
    return run_process(cmd, cwd=cwd, env=env, timeout=3600).wall_s


def fresh_cache(root: Path) -> dict:
    return clean_env(XDG_CACHE_HOME=tempfile.mkdtemp(prefix="xdg-", dir=root))


def paired(a, b, runs: int) -> tuple[list[float], list[float]]:
    """``runs`` wall times of ``a()`` and of ``b()``, run in turn A B A B."""
    ta, tb = [], []
    for _ in range(runs):
        ta.append(a())
        tb.append(b())
    return ta, tb


def med(values: list[float]) -> float:
    return statistics.median(values)


def spread(values: list[float]) -> str:
    return f"{med(values):.2f} ({min(values):.2f}-{max(values):.2f})"


def ratio(ta: list[float], tb: list[float]) -> float:
    return statistics.median(x / y for x, y in zip(ta, tb))


# ---------------------------------------------------------------- in this checkout


def parse_figures(root: Path, runs: int) -> dict:
    pickarm = pickarm_command()
    parallel, serial = paired(
        lambda: timed(pickarm + ["prepare"], fresh_cache(root)),
        lambda: timed(pickarm + ["prepare", "--jobs", "1"], fresh_cache(root)),
        runs,
    )
    warm_env = fresh_cache(root)
    warm = timed_runs(pickarm + ["prepare"], runs, cwd=REPO, env=warm_env, timeout=3600)
    return {"parallel": parallel, "serial": serial, "warm": [r.wall_s for r in warm]}


def first_simulate(root: Path, runs: int) -> dict:
    pickarm = pickarm_command()
    simulate = pickarm + ["simulate", "--backend", "engine", "--json"]

    def after_prepare() -> float:
        env = fresh_cache(root)
        timed(pickarm + ["prepare"], env)
        return timed(simulate, env, cwd=Path(tempfile.mkdtemp(dir=root)))

    def cold() -> float:
        return timed(simulate, fresh_cache(root), cwd=Path(tempfile.mkdtemp(dir=root)))

    prepared, unprepared = paired(after_prepare, cold, max(3, runs - 2))
    return {"prepared": prepared, "cold": unprepared}


STAGES_SCRIPT = r"""
import json, pickle, sys, time
t0 = time.perf_counter()
import blark
from blark import util, transform as tf
from blark.parse import get_parser
out = {"import blark": time.perf_counter() - t0}
t0 = time.perf_counter(); parser = get_parser(); out["build blark's Earley parser"] = time.perf_counter() - t0
from runner.backends.engine import parse
from runner.cli.prepare import hand_written_sources
from runner import PLC_DIR
lark_s = transform_s = pickle_s = 0.0
per_pou = []
for path in hand_written_sources(PLC_DIR):
    text = path.read_text(encoding="utf-8")
    comments, processed = util.find_and_clean_comments(text)
    trees = []
    for d in parse.split_declarations(processed):
        t0 = time.perf_counter(); tree = parser.parse(d.text, start="iec_source"); dt = time.perf_counter() - t0
        lark_s += dt
        from codegen.st.comments import blank_comments
        code = blank_comments(d.text, strings=True).split()
        first = " ".join(code[:2]) if code else "(comments only)"
        per_pou.append([path.name, first[:40], len(d.text), dt])
        t0 = time.perf_counter(); b = pickle.dumps(tree, protocol=5); tree = pickle.loads(b); pickle_s += time.perf_counter() - t0
        parse._shift(tree, d.lines_before, d.offset); trees.append(tree)
    t0 = time.perf_counter()
    source = tf.transform(source_code=text, tree=parse.join_trees(trees), comments=comments, filename=path)
    transform_s += time.perf_counter() - t0
    t0 = time.perf_counter(); pickle.loads(pickle.dumps(source, protocol=5)); pickle_s += time.perf_counter() - t0
out["lark's Earley parse of the declarations"] = lark_s
out["blark's transform of the trees"] = transform_s
out["pickling (trees and results, both ways)"] = pickle_s
print(json.dumps({"stages": out, "per_pou": per_pou}))
"""


def stages(runs: int) -> dict:
    results = [
        r.json()
        for r in timed_runs(
            [sys.executable, "-c", STAGES_SCRIPT],
            runs,
            warm_up=False,
            cwd=REPO,
            env=clean_env(),
            timeout=600,
        )
    ]
    names = list(results[0]["stages"])
    per_stage = {n: med([r["stages"][n] for r in results]) for n in names}
    per_pou = [
        row[:3] + [med([r["per_pou"][i][3] for r in results])]
        for i, row in enumerate(results[0]["per_pou"])
    ]
    return {"stages": per_stage, "per_pou": per_pou, "runs": runs}


# ---------------------------------------------------------------- fresh clones


def clone(root: Path, rev: str) -> Path:
    where = Path(tempfile.mkdtemp(prefix="clone-", dir=root))
    subprocess.run(["git", "clone", "-q", str(REPO), str(where / "fresh")], check=True)
    subprocess.run(["git", "checkout", "-q", rev], cwd=where / "fresh", check=True)
    shared = REPO.parent / "shared"
    if shared.is_dir():
        shutil.copytree(shared, where / "shared")
    return where / "fresh"


def fresh_clone_figures(root: Path, revs: list[str], runs: int) -> dict:
    env = clean_env()
    out = {
        rev: {"make venv": [], "first simulate": [], "second simulate": [], "make run": []}
        for rev in revs
    }
    for _ in range(runs):
        for rev in revs:
            checkout = clone(root, rev)
            out[rev]["make venv"].append(timed(["make", "venv"], env, checkout))
            simulate = [str(checkout / ".venv" / "bin" / "pickarm"), "simulate"]
            out[rev]["first simulate"].append(timed(simulate, env, checkout))
            out[rev]["second simulate"].append(timed(simulate, env, checkout))
            shutil.rmtree(checkout.parent, ignore_errors=True)
            checkout = clone(root, rev)
            out[rev]["make run"].append(timed(["make", "run"], env, checkout))
            shutil.rmtree(checkout.parent, ignore_errors=True)
    return out


# ---------------------------------------------------------------- the report


def report(
    parse_fig: dict, sim_fig: dict, stage_fig: dict | None, clones: dict | None, runs: int
) -> str:
    machine = (
        f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()})"
    )
    p, s = parse_fig, sim_fig
    lines = [
        START,
        "## First runs (`bench/first_run_bench.py`)",
        "",
        f"Machine: {machine}. Whole processes, wall seconds: median (min-max) of "
        f"{runs} runs; A and B run in turn and the ratio is the median of the pairs' ratios. "
        "IEC2C unset, every run with an empty cache of its own unless said. "
        f"Command: `bench/first_run_bench.py {' '.join(sys.argv[1:])}`.".replace(" `.", "`."),
        "",
        "| what | A | B | A/B |",
        "|---|---:|---:|---:|",
        f"| cold `pickarm prepare` (the parse of `plc/`, the C plant built, the shipped "
        f"configuration planned, its engine program compiled and built): "
        f"A one parse process per core, B `--jobs 1` "
        f"| {spread(p['parallel'])} | {spread(p['serial'])} | {ratio(p['parallel'], p['serial']):.2f} |",
        f"| `pickarm prepare`, parse cache warm | {spread(p['warm'])} | | |",
        f"| first `pickarm simulate` (engine, 2 rows, plan cache empty): A parse cache filled "
        f"by `pickarm prepare` (as `make venv` leaves it), B parse cache empty "
        f"| {spread(s['prepared'])} | {spread(s['cold'])} | {ratio(s['prepared'], s['cold']):.3f} |",
        "",
    ]
    if stage_fig:
        total = sum(stage_fig["stages"].values())
        lines += [
            f"One cold parse of `plc/` in one process, by stage (medians of "
            f"{stage_fig['runs']} runs):",
            "",
            "| stage | s | share |",
            "|---|---:|---:|",
        ]
        lines += [
            f"| {name} | {sec:.2f} | {sec / total:.0%} |"
            for name, sec in stage_fig["stages"].items()
        ]
        lines += [
            f"| total | {total:.2f} | |",
            "",
            "| file | declaration | characters | lark parse s | ms per 100 characters |",
            "|---|---|---:|---:|---:|",
        ]
        lines += [
            f"| {f} | `{d}` | {n} | {t:.2f} | {t / n * 1e5:.1f} |"
            for f, d, n, t in stage_fig["per_pou"]
        ]
        lines.append("")
    if clones:
        revs = list(clones)
        names = [f"HEAD (`{revs[0]}`)"] + [f"baseline (`{r}`)" for r in revs[1:]]
        head = [
            "| step | " + " | ".join(names) + (" | HEAD/baseline |" if len(revs) == 2 else " |"),
            "|---|" + "---:|" * len(revs) + ("---:|" if len(revs) == 2 else ""),
        ]
        lines += [
            "Fresh clones (`git clone`, `cp -r ../shared`, nothing installed, no cache; pip "
            "downloads every pinned package):",
            "",
        ] + head
        for step in ("make venv", "first simulate", "second simulate", "make run"):
            row = [spread(clones[r][step]) for r in revs]
            extra = (
                f" {ratio(clones[revs[0]][step], clones[revs[1]][step]):.2f} |"
                if len(revs) == 2
                else ""
            )
            name = {
                "first simulate": "first `pickarm simulate` after `make venv`",
                "second simulate": "second `pickarm simulate`",
                "make run": "`make run` from nothing (another clone)",
            }.get(step, f"`{step}`")
            lines.append(f"| {name} | " + " | ".join(row) + " |" + extra)
        lines.append("")
    lines.append(END)
    return "\n".join(lines) + "\n"


def options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=RUNS)
    parser.add_argument("--stages", action="store_true", help="also time one cold parse by stage")
    parser.add_argument(
        "--fresh-clone", action="store_true", help="also time fresh clones (network)"
    )
    parser.add_argument("--baseline", metavar="REV", help="with --fresh-clone: also time REV")


def section(args: argparse.Namespace) -> str:
    root = Path(tempfile.mkdtemp(prefix="pickarm-first-run-"))
    try:
        parse_fig = parse_figures(root, args.runs)
        sim_fig = first_simulate(root, args.runs)
        stage_fig = stages(3) if args.stages else None
        clones = None
        if args.fresh_clone:
            head = subprocess.run(
                ["git", "rev-parse", "--short", "HEAD"],
                cwd=REPO,
                check=True,
                capture_output=True,
                text=True,
            ).stdout.strip()
            revs = [head] + ([args.baseline] if args.baseline else [])
            clones = fresh_clone_figures(root, revs, max(1, min(args.runs, 3)))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return report(parse_fig, sim_fig, stage_fig, clones, args.runs)


def main() -> int:
    return bench_main(__doc__, START, END, section, options)


if __name__ == "__main__":
    sys.exit(main())
