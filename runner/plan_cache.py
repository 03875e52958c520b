"""What a simulation takes from the plan, cached by configuration and planner code.

A simulation needs little of a plan: the generated tables' ST text (what
``pickarm st`` writes, which the backends load with ``plc/``), the tables and circles the metrics compare against, and
section 5.3's start-stop counts.  Planning them imports numpy and the whole of
``codegen/``: some 150 ms, where a 16-row tray at 500x real time has 229 ms for
the whole process.  So :func:`planned_run` keeps them as one JSON file under
the cache directory, named by a key that covers everything they depend on:

* the configuration (its canonical bytes, :func:`codegen.config.canonical_config_bytes`);
* the planner's code: every ``codegen/*.py`` and this module, by content;
* numpy's version file (the fits run in numpy) and the Python version.

Any change to one of them plans anew.  A fresh plan goes through the same JSON
form as a cached one (floats as ``repr``, exact), so a warm and a cold run see
identical records.  A cache that cannot be read or written only costs time.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from codegen.table import AxisTable, CycleTables, MoveTable, Segment

#: Bump when the JSON layout changes.
FORMAT = 1

_CODEGEN_DIR = Path(__file__).resolve().parent.parent / "codegen"


@dataclass(frozen=True)
class PlannedCircle:
    """The circle of one arc (eq. 1), world frame, metres."""

    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class PlannedRun:
    """A plan as a simulation uses it (see the module docstring)."""

    config: object                     # codegen.config.Config: the key's configuration
    generated: dict[str, str]          # file name -> text, as `pickarm st` writes plc/generated/
    tables: CycleTables
    circle1: PlannedCircle             # trajectory 1 (drop 1)
    circle2: PlannedCircle             # trajectory 2 (drop 2)
    start_events: int                  # section 5.3, one cycle: start events of the planned path
    motor_starts: dict[str, int]       # ... and starts per motor

    @classmethod
    def from_plan(cls, plan) -> "PlannedRun":
        """From a :class:`codegen.plan.Plan`, through the JSON form."""
        return cls.from_json(plan.config, json.loads(json.dumps(_plan_json(plan))))

    @classmethod
    def from_json(cls, config, d: dict) -> "PlannedRun":
        tables = CycleTables(**{name: _table(t) for name, t in d["tables"].items()})
        circles = [PlannedCircle((c["center"][0], c["center"][1]), c["radius"])
                   for c in d["circles"]]
        return cls(config, dict(d["generated"]), tables, circles[0], circles[1],
                   d["start_events"], dict(d["motor_starts"]))


def _plan_json(plan) -> dict:
    from codegen.st import TABLES_FILE, plan_tables_text

    timing = plan.trajectory1.timing
    return {
        "format": FORMAT,
        "generated": {TABLES_FILE: plan_tables_text(plan)},
        "tables": {t.name: _table_json(t) for t in plan.tables.moves()},
        "circles": [{"center": [float(c.center[0]), float(c.center[1])], "radius": float(c.radius)}
                    for c in (plan.trajectory1.circle, plan.trajectory2.circle)],
        "start_events": int(timing.start_stops_planned),
        "motor_starts": {k: int(v) for k, v in timing.motor_starts_planned.items()},
    }


def _table_json(t: MoveTable) -> dict:
    def axis(a: AxisTable) -> list:
        return [[float(s.start_hz), float(s.end_hz), int(s.pulses), bool(s.forward)]
                for s in a.segments]
    return {"name": t.name, "shape": t.shape, "durations_s": [float(d) for d in t.durations_s],
            "x": axis(t.x), "y": axis(t.y)}


def _table(d: dict) -> MoveTable:
    def axis(rows: list) -> AxisTable:
        return AxisTable(tuple(Segment(a, b, n, f) for a, b, n, f in rows))
    return MoveTable(d["name"], d["shape"], tuple(d["durations_s"]), axis(d["x"]), axis(d["y"]))


# ---------------------------------------------------------------- the cache

def cache_dir() -> Path:
    """``$XDG_CACHE_HOME/pickarm/plans`` when set, else ``.cache/pickarm/plans``
    in the repository (gitignored), beside the build and parse caches."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else _CODEGEN_DIR.parent / ".cache"
    return base / "pickarm" / "plans"


def _code_files() -> list[Path]:
    files = sorted(_CODEGEN_DIR.glob("*.py")) + [Path(__file__).resolve()]
    spec = importlib.util.find_spec("numpy")      # locates numpy without importing it
    if spec is not None and spec.origin:
        files.append(Path(spec.origin).with_name("version.py"))
    return files


def cache_key(config) -> str:
    """The file name of ``config``'s entry (see the module docstring)."""
    from codegen.config import canonical_config_bytes

    digest = hashlib.sha256(f"pickarm plan cache {FORMAT}\0{sys.version}\0".encode())
    digest.update(canonical_config_bytes(config))
    for path in _code_files():
        try:
            content = path.read_bytes()
        except OSError:
            content = b"(missing)"
        digest.update(f"\0{path.name}\0".encode() + hashlib.sha256(content).digest())
    return digest.hexdigest()[:32]


def planned_run(config, use_cache: bool = True) -> PlannedRun:
    """``config``'s :class:`PlannedRun`: from the cache when it holds the entry,
    else planned (codegen.plan.plan) and stored.  Planning errors propagate."""
    entry = cache_dir() / f"{cache_key(config)}.json" if use_cache else None
    if entry is not None:
        try:
            d = json.loads(entry.read_text(encoding="utf-8"))
            if isinstance(d, dict) and d.get("format") == FORMAT:
                return PlannedRun.from_json(config, d)
        except (OSError, ValueError, KeyError, TypeError, IndexError):
            pass                                    # absent or unreadable: plan anew
    from codegen.plan import plan

    d = json.loads(json.dumps(_plan_json(plan(config))))
    if entry is not None:
        _store(entry, d)
    return PlannedRun.from_json(config, d)


def _store(entry: Path, d: dict) -> None:
    from codegen.atomic import write_atomic
    from codegen.errors import PickarmError

    try:
        write_atomic(entry, json.dumps(d, sort_keys=True, separators=(",", ":")) + "\n")
    except (OSError, PickarmError):                 # a read-only cache only costs time
        pass
