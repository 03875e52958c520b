"""The optional extras (pyproject.toml): a command whose packages are missing
says so in one line, before any work, and the table matches pyproject.toml."""

from __future__ import annotations

import tomllib

import pytest
from conftest import REPO

from runner.cli import command
from runner.cli.main import main


@pytest.mark.parametrize(
    ("extra", "argv"),
    [
        ("sweep", ["sweep", "no-such-spec.toml"]),
        ("fit", ["motor", "fit"]),
        (
            "opcua",
            ["plant", "serve", "--modbus", "127.0.0.1:0", "--opcua", "opc.tcp://127.0.0.1:0"],
        ),
    ],
)
def test_a_missing_extra_is_one_line_and_exit_2(extra, argv, monkeypatch, capsys, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(command.EXTRAS, extra, ("pickarm_no_such_package",))
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("pickarm: error: ")
    assert "pickarm_no_such_package" in err and f"'.[{extra}]'" in err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_the_extras_table_names_what_pyproject_pins():
    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    for extra, modules in command.EXTRAS.items():
        pinned = {spec.split("==")[0].lower() for spec in extras[extra]}
        assert pinned == set(modules), extra


def test_the_venv_builds_pickarm_with_the_backend_pyproject_requires():
    # make installs with --no-build-isolation: the venv's setuptools, pinned in
    # constraints.txt, is the build backend, so it must be pyproject.toml's own
    requires = tomllib.loads((REPO / "pyproject.toml").read_text())["build-system"]["requires"]
    pins = {
        line.split("==")[0].lower(): line.strip()
        for line in (REPO / "constraints.txt").read_text().splitlines()
        if "==" in line and not line.startswith("#")
    }
    for spec in requires:
        assert pins.get(spec.split("==")[0].lower()) == spec
    assert "wheel" in pins  # setuptools 69's bdist_wheel comes from the wheel package
    assert "--no-build-isolation" in (REPO / "Makefile").read_text()
