"""``pickarm plan``: the printed table, the JSON, and every bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import run_json

from runner.cli.main import main

REPO = Path(__file__).resolve().parents[2]


def run(capsys, *argv: str) -> tuple[int, str, str]:
    status = main(["plan", *argv])
    out, err = capsys.readouterr()
    return status, out, err


#: What auto (the shipped planning.method) says of the method it chose
#: (tests/plan/test_motor_gate.py tests it).
AUTO_NOTE = "pickarm: note: planning.method auto -> "


def planner_lines(err: str) -> list[str]:
    """stderr less the motor model's warnings (tests/plant test those) and
    auto's note of its choice."""
    return [
        line
        for line in err.splitlines()
        if "motor model" not in line and not line.startswith(AUTO_NOTE)
    ]


@pytest.mark.slow
def test_table_for_both_trajectories(capsys):
    """The arcs' Table 7 (the exact method: whole pulses summing to the move)."""
    status, out, err = run(capsys, "--method", "exact")
    assert status == 0 and planner_lines(err) == []
    assert "trajectory 1:" in out and "trajectory 2:" in out
    lines = out.splitlines()
    totals = [line.split() for line in lines if line.startswith("total")]
    assert totals == [["total", "2300", "0"], ["total", "4220", "0"]]
    rows = [line for line in lines if line[:4].strip().isdigit()]
    assert len(rows) == 20
    assert "rectangular 3.43" in out


@pytest.mark.slow
def test_paper_method_prints_fractional_pulses(capsys):
    status, out, _ = run(capsys, "--method", "paper")
    assert status == 0
    assert "2315.8" in out and "method paper" in out


@pytest.mark.slow
def test_sections_option(capsys):
    status, out, _ = run(capsys, "--method", "exact", "--sections", "4", "--json")
    assert status == 0
    d = json.loads(out)
    assert len(d["sections"]) == 4 and len(d["trajectory2"]["sections"]) == 4
    assert d["totals"] == {"x_pulses": 2300, "y_pulses": 0}


def test_json_keys(capsys):
    """The arc methods' JSON (the blended plan's: tests/plan/test_motor_gate.py)."""
    status, out, _ = run(capsys, "--method", "exact", "--json")
    assert status == 0
    d = json.loads(out)
    for key in (
        "circle",
        "interpolation",
        "path_poly",
        "x_profile",
        "sections",
        "totals",
        "timing",
        "trajectory2",
    ):
        assert key in d
    assert set(d["circle"]) >= {"center", "radius", "central_angle_deg"}
    assert d["circle"]["central_angle_deg"] == pytest.approx(39.46323, abs=1e-5)
    assert len(d["interpolation"]) == 13 and len(d["interpolation"][0]) == 2
    assert d["path_poly"][0] == pytest.approx(-27.6595, rel=1e-3)  # highest order first
    assert set(d["x_profile"]) >= {"accel_s", "cruise_s", "total_s"}
    section_keys = {
        "t_start_s",
        "t_end_s",
        "x_freq_hz",
        "x_pulses",
        "x_dir",
        "y_freq_hz",
        "y_pulses",
        "y_dir",
    }
    assert all(section_keys <= set(s) for s in d["sections"])
    assert all(isinstance(s["x_pulses"], int) for s in d["sections"])
    assert set(d["timing"]) >= {
        "rectangular_s",
        "planned_s",
        "saving_per_cycle_s",
        "start_stops_rectangular",
        "start_stops_planned",
    }
    assert d["trajectory2"]["totals"]["x_pulses"] == 4220
    assert set(d["trajectory2"]) >= {"circle", "sections", "totals", "timing"}


def test_paper_json_has_float_pulses(capsys):
    _, out, _ = run(capsys, "--json", "--method", "paper")
    d = json.loads(out)
    assert all(isinstance(s["x_pulses"], float) for s in d["sections"])
    assert d["totals"]["x_pulses"] == pytest.approx(2315.8, abs=0.1)


def test_output_is_byte_identical(capsys):
    assert run(capsys, "--json") == run(capsys, "--json")


def write(tmp_path: Path, text: str) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


BAD_FILES = {
    # the arc's own check (auto plans the blended move there: it needs no circle)
    "collinear": ('[planning]\nmethod = "exact"\n[geometry]\narc_rise_m = 0.0\n', "collinear"),
    "apex below": ("[geometry]\narc_rise_m = -0.01\n", "not above the chord"),
    "start-stop not below max": (
        "[motion]\nstart_stop_speed_rpm = 700.0\n",
        "start_stop_speed_rpm",
    ),
    "zero": ("[drive]\nlead_m = 0.0\n", "drive.lead_m"),
    "negative": ("[motion]\nmax_accel_m_s2 = -0.1\n", "motion.max_accel_m_s2"),
    "nan": ("[geometry]\ndrop1_x_m = nan\n", "geometry.drop1_x_m"),
    "infinite": ("[plc]\nmax_pulse_hz = inf\n", "plc.max_pulse_hz"),
    "no sections": ("[planning]\nsections = 0\n", "planning.sections"),
    "frequency above the pulse output": ("[plc]\nmax_pulse_hz = 1000.0\n", "plc.max_pulse_hz"),
    "typo": ("[motion]\nmax_sped_rpm = 600.0\n", "motion.max_sped_rpm"),
    "wrong type": ('[planning]\nsections = "ten"\n', "planning.sections"),
    "malformed": ("[planning\nsections = 10\n", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_config_files(capsys, tmp_path, case):
    text, fragment = BAD_FILES[case]
    path = write(tmp_path, text)
    before = sorted(os.listdir(tmp_path))
    status, out, err = run(capsys, "--config", path)
    assert status == 2
    assert out == ""
    assert err.startswith("pickarm: error: ") and err.count("\n") == 1
    assert fragment in err
    assert "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == before  # nothing written


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--sections", "0"], "planning.sections"),
        (["--sections", "-3"], "planning.sections"),
        (["--config", "/nonexistent/pickarm.toml"], "cannot read"),
    ],
)
def test_bad_values_on_the_command_line(capsys, argv, fragment):
    status, out, err = run(capsys, *argv)
    assert status == 2 and out == ""
    assert err.startswith("pickarm: error: ") and err.count("\n") == 1
    assert fragment in err


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--sections", "many"], "'many' is not a whole number"),
        (["--method", "guess"], "invalid choice"),
    ],
)
def test_malformed_options(capsys, argv, fragment):
    assert main(["plan", *argv]) == 2
    _, err = capsys.readouterr()
    assert fragment in err and err.count("\n") == 1 and err.startswith("pickarm: error: plan: ")


def test_plan_writes_nothing(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run(capsys)[0] == 0 and run(capsys, "--json")[0] == 0
    assert list(tmp_path.iterdir()) == []


def _pickarm() -> list[str]:
    script = REPO / ".venv" / "bin" / "pickarm"
    if script.exists():
        return [str(script)]
    return [sys.executable, "-m", "runner.cli.main"]


@pytest.mark.slow
def test_subprocess_bad_input_has_no_traceback(tmp_path):
    path = write(tmp_path, "[geometry]\narc_rise_m = -0.01\n")
    proc = subprocess.run(
        [*_pickarm(), "plan", "--config", path],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.startswith("pickarm: error: ") and proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


@pytest.mark.slow
def test_subprocess_plan_succeeds():
    assert run_json([*_pickarm(), "plan", "--json"], timeout=120)["totals"]["x_pulses"] == 2300


@pytest.mark.slow
def test_the_command_keeps_every_exit_status_and_all_its_output(tmp_path):
    """The pickarm command ends without the interpreter's teardown
    (runner.cli.entry): statuses and buffered output must be what main gives."""
    cases = [
        (["--help"], 0, "usage: pickarm", ""),
        (["plan", "--bogus"], 2, "", "unrecognized arguments: --bogus"),
        (["plan", "--sections", "40"], 0, "trajectory 2", "pickarm: warning: move lift"),
    ]
    for argv, status, out, err in cases:
        proc = subprocess.run([*_pickarm(), *argv], capture_output=True, text=True, timeout=120)
        assert proc.returncode == status, proc.stderr
        assert out in proc.stdout and err in proc.stderr and "Traceback" not in proc.stderr
    full = subprocess.run([*_pickarm(), "plan", "--json"], capture_output=True, timeout=120).stdout
    out = tmp_path / "plan.json"
    with out.open("wb") as fh:  # a file, fully buffered: flushed at the end
        assert (
            subprocess.run([*_pickarm(), "plan", "--json"], stdout=fh, timeout=120).returncode == 0
        )
    assert out.read_bytes() == full and json.loads(full)
    head = subprocess.run(
        f"{' '.join(_pickarm())} plan --json | head -c 10",
        shell=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert head.stdout == full[:10].decode() and "Traceback" not in head.stderr


def test_exit_status_of_a_system_exit():
    from runner.cli.main import _exit_status

    assert [_exit_status(c) for c in (None, 0, 2, 256 + 3)] == [0, 0, 2, 3]
    assert _exit_status("a message") == 1


def test_a_lengthened_move_says_so_under_its_time_law(capsys):
    """Trajectory 2 cruises at the speed limit; its whole pulses need the
    sections slightly longer than the law (codegen.plan.whole_pulses.time_scale)."""
    from codegen.config import config_with, load_config
    from codegen.plan.planner import plan

    p = plan(config_with(load_config(None), method="exact"))
    assert main(["plan", "--method", "exact"]) == 0
    blocks = capsys.readouterr().out.split("\n\n")
    for traj, text in zip(p.trajectories(), blocks):
        lengthened = abs(traj.sections[-1].t_end_s - traj.x_profile.total_s) > 1e-9
        assert ("sections lengthened to" in text) == lengthened
    assert "sections lengthened to 2.80500 s" in blocks[1]


@pytest.mark.slow
def test_sections_shorter_than_two_scans_are_planned_but_not_played(tmp_path, capsys):
    """The PLC queues one section ahead and the pulse output takes one queued
    section per scan: a section under two scans cannot be played seamlessly.
    Planning such sections is fine (the benchmark plans 1000); writing them as
    a PLC table, or simulating them, is refused."""
    cfg = tmp_path / "slow_scan.toml"
    cfg.write_text("[plc]\nscan_time_s = 0.25\n", encoding="utf-8")
    assert main(["plan", "--config", str(cfg)]) == 0
    capsys.readouterr()
    out = tmp_path / "st"
    for argv in (
        ["st", "--out", str(out)],
        ["simulate", "--backend", "engine", "--build", str(tmp_path / "b")],
    ):
        assert main(argv + ["--config", str(cfg)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "shorter than 2 scans of plc.scan_time_s" in err
    assert not out.exists()
    assert main(["plan", "--sections", "1000"]) == 0


def test_the_motor_models_warnings_follow_the_planners(capsys):
    """The motor model's check is composed after the planner's, on stderr and
    in the JSON's warnings alike (the undamped example's arcs lose Y steps on
    the model, so `warn` has something to say); at microstepping 8 it finds nothing."""
    undamped = Path(__file__).parents[2] / "examples" / "undamped.toml"
    status, out, err = run(capsys, "--config", str(undamped), "--motor-check", "warn", "--json")
    assert status == 0
    lines = [line.removeprefix("pickarm: warning: ") for line in err.splitlines()]
    assert json.loads(out)["warnings"] == lines
    assert any("motor model" in line for line in lines)


@pytest.mark.slow
def test_microstepped_tables_give_the_motor_model_nothing_to_warn_about(tmp_path, capsys):
    cfg = tmp_path / "ms8.toml"
    cfg.write_text("[drive]\nmicrostepping = 8\n", encoding="utf-8")
    status, _, err = run(capsys, "--config", str(cfg))
    assert (
        status == 0 and [line for line in err.splitlines() if not line.startswith(AUTO_NOTE)] == []
    )


def test_sections_too_short_for_whole_pulses_are_warned_about(capsys):
    """2 / dt**2 pulses/s^2 of rounding exceeds 0.1 m/s^2 (2000 pulses/s^2)
    for sections under sqrt(2 / 2000) = 31.6 ms: at 40 sections the lift's
    25 ms sections are warned about, the arcs' (46 ms, 70 ms) are not."""
    assert main(["plan"]) == 0
    assert planner_lines(capsys.readouterr().err) == []
    assert main(["plan", "--sections", "40"]) == 0
    err = planner_lines(capsys.readouterr().err)
    assert [line.split(":")[2].strip() for line in err] == ["move lift", "move descent"]
    assert all(
        line.startswith("pickarm: warning: ") and "planning.sections" in line for line in err
    )


def test_readme_comparison_table_is_current(repo):
    """README's table of the three ways of making the trip is the plan's."""
    import re

    from codegen.config import load_config
    from codegen.plan.planner import plan

    text = (repo / "README.md").read_text(encoding="utf-8")
    rows = re.findall(
        r"^\| ([12]) \| ([^|]+) \| ([\d.]+) \| ([\d.]+) \| (\d) / (\d) \| ([\d.]+) \| ([\d.]+) \|$",
        text,
        flags=re.M,
    )
    assert len(rows) == 6
    names = {
        "rectangular (Figure 3)": "rectangular",
        "paper: lift, then arc": "paper_arc",
        "blended": "blended",
    }
    # the shipped plan (auto: blended) carries the comparison of each drop position
    timings = [b.timing for b in plan(load_config(None)).blended]
    for traj, label, out, back, sx, sy, cycle, per_hour in rows:
        m = timings[int(traj) - 1].method(names[label.strip()])
        assert (
            f"{m.out_s:.3f}",
            f"{m.back_s:.3f}",
            f"{m.cycle_s:.3f}",
            f"{m.rows_per_hour:.1f}",
        ) == (out, back, cycle, per_hour)
        assert (m.motor_starts["x"], m.motor_starts["y"]) == (int(sx), int(sy))
