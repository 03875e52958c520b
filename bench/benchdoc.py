"""What every benchmark of bench/ shares: the machine it ran on, the command it
times, a whole process run and timed, and its own section of
docs/benchmarks.md written from one ``main()``."""

from __future__ import annotations

import argparse
import json
import os
import platform
import select
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
BENCH_FILE = REPO / "docs" / "benchmarks.md"


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo (or what platform knows)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def pickarm_command() -> list[str]:
    """The installed console script beside this interpreter, else the module."""
    script = Path(sys.executable).with_name("pickarm")
    return [str(script)] if script.exists() else [sys.executable, "-m", "runner.cli.main"]


def process_env(**extra: str) -> dict[str, str]:
    """The environment of an ordinary run, with ``extra`` set: this one with
    bytecode caching on, as on an ordinary installation."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env.update(extra)
    return env


@dataclass(frozen=True)
class Run:
    """One whole process: wall time from start to exit; CPU time (user +
    system) and peak resident memory as the operating system accounts the
    finished process and the children it waited for (``os.wait4``)."""

    wall_s: float
    cpu_s: float
    peak_mib: float
    returncode: int
    stdout: str
    stderr: str

    def json(self) -> Any:
        return json.loads(self.stdout)


def run_process(
    cmd: Sequence[str],
    *,
    env: dict[str, str] | None = None,
    cwd: Path | str | None = None,
    timeout: float = 1800.0,
    ok: tuple[int, ...] | None = (0,),
) -> Run:
    """Run ``cmd`` to its end and time it.  An exit status outside ``ok``
    (``None``: any is a result) or a run past ``timeout`` seconds ends the
    bench with a message naming the command.  The output goes to files, so
    that no pipe is read while the process runs and the wait is the one that
    reaps it: the kernel's accounting of it is then this run's alone."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(list(cmd), cwd=cwd, env=env, stdout=out, stderr=err)
        exited = os.pidfd_open(proc.pid)
        try:
            timed_out = not select.select([exited], [], [], timeout)[0]
            if timed_out:
                proc.kill()  # not reaped yet: the pid is still this child's
            _, status, usage = os.wait4(proc.pid, 0)
        except BaseException:  # interrupted: the process goes with the bench
            proc.kill()
            proc.wait()
            raise
        finally:
            os.close(exited)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        run = Run(
            wall,
            usage.ru_utime + usage.ru_stime,
            usage.ru_maxrss / 1024.0,
            proc.returncode,
            out.read().decode(errors="replace"),
            err.read().decode(errors="replace"),
        )
    if timed_out:
        raise SystemExit(f"bench: {' '.join(cmd)} ran past {timeout:g} s")
    if ok is not None and run.returncode not in ok:
        raise SystemExit(
            f"bench: {' '.join(cmd)} failed ({run.returncode}): "
            f"{(run.stderr or run.stdout).strip()[-2000:]}"
        )
    return run


def timed_runs(
    cmd: Sequence[str],
    runs: int,
    *,
    warm_up: bool = True,
    before: Callable[[], object] | None = None,
    **how: Any,
) -> list[Run]:
    """``runs`` runs of ``cmd`` (:func:`run_process` with ``how``), after one
    unmeasured run whose exit status is not looked at (caches and bytecode
    warm) unless ``warm_up`` is false; ``before`` runs, untimed, before each
    measured run."""
    if warm_up:
        run_process(cmd, **{**how, "ok": None})
    measured = []
    for _ in range(runs):
        if before is not None:
            before()
        measured.append(run_process(cmd, **how))
    return measured


def bench_main(
    doc: str | None,
    start: str,
    end: str,
    section: Callable[[argparse.Namespace], str | None],
    options: Callable[[argparse.ArgumentParser], object] | None = None,
    argv: list[str] | None = None,
) -> int:
    """A bench's ``main()``: its options (``options`` adds them to the
    parser, ``--no-write`` is every bench's), its section made by
    ``section(args)`` and printed, then put in docs/benchmarks.md between
    ``start`` and ``end`` unless ``--no-write``.  ``section`` returns None
    when it has nothing to write (it has said why)."""
    parser = argparse.ArgumentParser(description=(doc or "").strip().splitlines()[0])
    if options is not None:
        options(parser)
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/ alone")
    args = parser.parse_args(argv)
    text = section(args)
    if text is None:
        return 0
    sys.stdout.write(text if text.endswith("\n") else text + "\n")
    if not args.no_write:
        write_section(text, start, end)
        print(f"wrote {BENCH_FILE.relative_to(REPO)}")
    return 0


def write_section(section: str, start: str, end: str) -> None:
    """Put ``section`` between its markers in docs/benchmarks.md, atomically."""
    from codegen.files import write_atomic

    old = BENCH_FILE.read_text(encoding="utf-8") if BENCH_FILE.exists() else ""
    write_atomic(BENCH_FILE, replace_section(old, section, start, end))


def replace_section(text: str, section: str, start: str, end: str) -> str:
    """``text`` with the part between the ``start`` and ``end`` markers replaced
    by ``section`` (which carries the markers), appended if absent."""
    if start in text and end in text:
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        return head + section.rstrip("\n") + tail
    if not text:
        text = "# Benchmarks\n\nGenerated by the scripts in `bench/` (`make bench`).\n"
    return text.rstrip("\n") + "\n\n" + section
