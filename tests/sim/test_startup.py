"""What a warm ``pickarm simulate --backend matiec`` loads (docs/benchmarks.md,
issue 19: a full tray's whole process at 1000x real time has about 106 ms).

A fresh process runs the command twice on caches of its own: the first plans,
builds and stores; the second, warm, must take only its own path.  The
modules listed here are each some milliseconds of start-up (numpy ~75 ms,
the planner, logging, tomllib, subprocess), or belong to other paths (the
embedded engine and blark, CAN, the network plant, the dynamic plant, the
trace writer): none of them may load.
"""

from __future__ import annotations

import json
import os
import sys

import pytest
from conftest import REPO, run_json

#: Modules a warm matiec simulation without faults, trace, CAN or network
#: must not import (a name covers its submodules).
NOT_ON_THE_WARM_PATH = (
    "numpy",
    "codegen.plan",
    "codegen.st.write",
    "codegen.motor.stepper",
    "codegen.motor.motor_check",
    "logging",
    "subprocess",
    "tomllib",
    "blark",
    "lark",
    "can",
    "canopen",
    "cantools",
    "tqdm",
    "runner.backends.engine",
    "runner.can",
    "runner.io",
    "runner.plant.dynamic",
    "runner.sim.trace",
    "runner.sim.motor_run",
)

RUN = """
import json, sys
from runner.cli.main import main
status = main(["simulate", "--backend", "matiec", "--json", "--rows", "2"])
loaded = sorted(sys.modules)
with open(sys.argv[1], "w") as fh:
    json.dump({"status": status, "modules": loaded}, fh)
"""


def _loaded(modules: list[str]) -> list[str]:
    return sorted(
        m for m in modules for name in NOT_ON_THE_WARM_PATH if m == name or m.startswith(name + ".")
    )


@pytest.mark.slow
def test_a_warm_matiec_simulation_loads_only_its_own_path(matiec, tmp_path):
    env = {
        **{k: v for k, v in os.environ.items() if k not in ("XDG_CACHE_HOME", "PYTHONPATH")},
        "XDG_CACHE_HOME": str(tmp_path / "xdg"),
        "IEC2C": str(matiec.iec2c),
    }
    runs = []
    for n in range(2):  # cold (plans, builds, stores), then warm
        out = tmp_path / f"run{n}.json"
        report = run_json([sys.executable, "-c", RUN, str(out)], cwd=REPO, env=env)
        runs.append(json.loads(out.read_text()))
        assert runs[-1]["status"] == 0
        assert report["stop_reason"] == "done"
    cold, warm = (_loaded(r["modules"]) for r in runs)
    # the check sees a heavy import: the cold run plans with numpy and compiles with subprocess
    assert {"numpy", "codegen.plan", "subprocess"} <= set(cold)
    assert warm == []
