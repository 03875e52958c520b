"""Shared fixtures. Tests that need matiec take the ``matiec`` fixture and skip,
with the reason printed in pytest's summary (-ra), when it is absent; tests of
the C twins take ``csim_lib`` and skip when gcc cannot build runner/csim; the
OpenPLC v3 tests take ``openplc`` (the checkout ``OPENPLC`` names), ``netns``
(a loopback-only namespace) and ``openplc_core`` (the core built for the soft
PLC's program) and skip the same way (tests/openplc).  ``run_json`` runs a
fresh process and reads the JSON it prints."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

from runner.backends.matiec.toolchain import find_matiec, matiec_absent_reason

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"


@pytest.fixture(scope="session")
def matiec():
    reason = matiec_absent_reason()
    if reason:
        pytest.skip(reason)
    return find_matiec()


@pytest.fixture(scope="session")
def csim_lib():
    from codegen.errors import PickarmError
    from runner import csim

    try:
        return csim.get_lib()
    except PickarmError as exc:
        pytest.skip(f"runner/csim cannot be built here: {exc}")


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


def run_json(
    cmd: Sequence[str],
    *,
    env: dict[str, str] | None = None,
    cwd: Path | str | None = None,
    timeout: float = 600,
    ok: tuple[int, ...] = (0,),
) -> Any:
    """Run ``cmd`` as a fresh process (its own interpreter: a crash, an import
    or a cache is its own) and return its standard output read as JSON, after
    asserting that it exited with a status in ``ok`` (its standard error is
    the message when not)."""
    done = subprocess.run(
        list(cmd), cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert done.returncode in ok, done.stderr
    return json.loads(done.stdout)


def tables_for(config) -> str:
    """The text of ``pa_tables.st`` for ``config``: planned, then rendered, as
    ``pickarm st`` does it (with ``planning.method = "auto"``, the method it
    chose, which on the configurations tested is also the motor check's)."""
    from codegen.plan.planner import plan
    from codegen.st.write import tables_text

    planned = plan(config)
    return tables_text(planned.tables, planned.config)


@pytest.fixture(scope="session")
def openplc():
    from runner.openplc.checkout import find_checkout, openplc_absent_reason

    reason = openplc_absent_reason()
    if reason:
        pytest.skip(reason)
    return find_checkout()


@pytest.fixture(scope="session")
def netns():
    """The command prefix of a loopback-only network namespace."""
    from runner.openplc.netns import isolation

    prefix, why = isolation()
    if why:
        pytest.skip(f"no network namespace here: {why}")
    return prefix


@pytest.fixture(scope="session")
def openplc_core(openplc, matiec, repo):
    from runner.backends.base import program_sources
    from runner.openplc.build import build_core

    return build_core(program_sources(repo / "plc"), 0.001, openplc, matiec)
