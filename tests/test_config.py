"""Configuration: defaults, overrides, validation, canonical form."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from codegen.config import (
    canonical_config_bytes,
    config_from_dict,
    config_sha256,
    config_to_dict,
    config_with,
    load_config,
)
from codegen.errors import ConfigError

DEFAULT_TOML = Path(__file__).resolve().parent.parent / "codegen" / "default.toml"


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_default_holds_the_papers_values():
    c = load_config(None)
    g, m, d, p = c.geometry, c.motion, c.drive, c.planning
    assert (g.tray_mouth_height_m, g.arc_rise_m, g.drop1_x_m) == (0.042, 0.01, 0.115)
    assert g.drop2_x_m == pytest.approx(0.115 + 0.096, abs=1e-12)
    assert (m.start_stop_speed_rpm, m.max_speed_rpm, m.max_accel_m_s2, m.motor_start_time_s) == (
        100.0,
        600.0,
        0.1,
        0.02,
    )
    assert (d.steps_per_rev, d.microstepping, d.lead_m) == (200, 1, 0.010)
    assert (p.angular_step_deg, p.fit_order, p.sections, p.method) == (
        3.523,
        4,
        10,
        "auto",
    )  # the fastest method passing the motor check
    assert c.plc.scan_time_s == 0.001


def test_derived_quantities():
    c = load_config(None)
    assert c.steps_per_m == pytest.approx(20000.0)  # eq. 20: 100 x 200
    assert c.start_stop_speed_m_s == pytest.approx(0.01667, abs=1e-5)
    assert c.max_speed_m_s == pytest.approx(0.1)
    doubled = config_with(c, {"drive.microstepping": 2})
    assert doubled.steps_per_m == pytest.approx(2 * c.steps_per_m)


def test_none_reads_the_shipped_file():
    assert load_config(None) == load_config(DEFAULT_TOML)


def test_partial_file_keeps_the_other_defaults(tmp_path):
    c = load_config(write(tmp_path, "[planning]\nsections = 20\n[geometry]\ndrop1_x_m = 0.12\n"))
    assert c.planning.sections == 20
    assert c.geometry.drop1_x_m == 0.12
    assert c.motion == load_config(None).motion


def test_integer_is_accepted_for_a_float_key(tmp_path):
    c = load_config(write(tmp_path, "[motion]\nmax_speed_rpm = 500\n"))
    assert c.motion.max_speed_rpm == 500.0 and isinstance(c.motion.max_speed_rpm, float)


def test_config_is_frozen():
    c = load_config(None)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.planning.sections = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    "text, key",
    [
        ("[motion]\nmax_sped_rpm = 600.0\n", "motion.max_sped_rpm"),
        ("[motoin]\nmax_speed_rpm = 600.0\n", "motoin"),
        ('[motion]\nmax_speed_rpm = "fast"\n', "motion.max_speed_rpm"),
        ("[planning]\nsections = 2.5\n", "planning.sections"),
        ("[planning]\nsections = true\n", "planning.sections"),
        ('[planning]\nmethod = "magic"\n', "planning.method"),
        ('[planning]\nshape = "sine"\n', "planning.shape"),
        ("[planning]\nsections = 0\n", "planning.sections"),
        ("[drive]\nlead_m = 0.0\n", "drive.lead_m"),
        ("[motion]\nmax_accel_m_s2 = -0.1\n", "motion.max_accel_m_s2"),
        ("[motion]\nmax_accel_m_s2 = nan\n", "motion.max_accel_m_s2"),
        ("[geometry]\ndrop1_x_m = inf\n", "geometry.drop1_x_m"),
        ("[geometry]\narc_rise_m = -inf\n", "geometry.arc_rise_m"),
        ("[plc]\nmax_pulse_hz = 0\n", "plc.max_pulse_hz"),
        ("[drive]\nsteps_per_rev = 0\n", "drive.steps_per_rev"),
        ("[motion]\nstart_stop_speed_rpm = 600.0\n", "motion.start_stop_speed_rpm"),
        ("[planning]\nfit_intervals = 3\n", "planning.fit_intervals"),
        ("geometry = 5\n", "[geometry]"),
    ],
)
def test_bad_values_name_their_key(tmp_path, text, key):
    with pytest.raises(ConfigError) as err:
        load_config(write(tmp_path, text))
    message = str(err.value)
    assert key in message
    assert "\n" not in message


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "absent.toml")


def test_directory_is_not_a_file(tmp_path):
    with pytest.raises(ConfigError, match="is a directory, not a regular file"):
        load_config(tmp_path)


def test_malformed_toml(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML") as err:
        load_config(write(tmp_path, "[motion\nmax_speed_rpm = \n"))
    assert "\n" not in str(err.value)


def test_binary_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError):
        load_config(path)


def test_config_with_validates_and_ignores_none():
    c = load_config(None)
    assert config_with(c, sections=None, method=None) == c
    assert config_with(c, sections=7, method="paper").planning.sections == 7
    with pytest.raises(ConfigError, match=r"planning.sections"):
        config_with(c, sections=0)
    with pytest.raises(ConfigError, match="unknown key"):
        config_with(c, {"motion.nope": 1.0})


def test_canonical_form_is_stable_and_complete():
    a, b = load_config(None), load_config(DEFAULT_TOML)
    assert canonical_config_bytes(a) == canonical_config_bytes(b)
    assert config_sha256(a) == config_sha256(b)
    assert len(config_sha256(a)) == 64
    decoded = json.loads(canonical_config_bytes(a))
    # planning.motor_check decides whether a table leaves the planner, not what
    # it holds, so it is the one key the canonical form leaves out
    expected = config_to_dict(a)
    del expected["planning"]["motor_check"]
    assert decoded == expected
    assert set(decoded) == {
        "geometry",
        "motion",
        "drive",
        "planning",
        "plc",
        "simulation",
        "motor",
        "load",
        "can",
    }
    assert set(decoded["load"]) == {"x", "y"}


def test_hash_follows_every_value():
    c = load_config(None)
    assert config_sha256(config_with(c, sections=11)) != config_sha256(c)
    assert config_sha256(config_with(c, {"plc.scan_time_s": 0.002})) != config_sha256(c)


def test_round_trip_through_dict():
    c = load_config(None)
    assert config_from_dict(config_to_dict(c), defaults=False) == c
    with pytest.raises(ConfigError, match="missing key"):
        config_from_dict({"geometry": {}}, defaults=False)


def _leaves(d):
    for value in d.values():
        if isinstance(value, dict):
            yield from _leaves(value)
        else:
            yield value


def test_all_values_are_finite():
    values = list(_leaves(config_to_dict(load_config(None))))
    assert len(values) > 40
    for value in values:
        if isinstance(value, float):
            assert math.isfinite(value)


# -- the dynamic motor model's sections ---------------------------------------------


def test_default_motor_is_the_datasheets():
    """codegen/default.toml's [motor]: the cnc3d.com.au "Nema23 Stepper Motor
    - 2.45N.m" specification table; Km from the holding torque with both
    phases at the rated current."""
    m = load_config(None).motor
    assert (m.resistance_ohm, m.inductance_h, m.holding_torque_n_m, m.rated_current_a) == (
        1.2,
        0.004,
        2.45,
        3.0,
    )
    assert (m.rotor_teeth, m.detent_torque_n_m, m.rotor_inertia_kg_m2) == (50, 0.09, 6.0e-5)
    assert m.km_n_m_per_a == pytest.approx(2.45 / (math.sqrt(2) * 3.0))


def test_load_sections_are_per_axis(tmp_path):
    c = load_config(write(tmp_path, "[load.y]\nmoving_mass_kg = 4.5\n"))
    d = load_config(None)
    assert c.load.y.moving_mass_kg == 4.5
    assert c.load.y.screw_length_m == d.load.y.screw_length_m and c.load.x == d.load.x
    assert config_with(d, {"load.x.screw_efficiency": 0.8}).load.x.screw_efficiency == 0.8
    assert config_sha256(config_with(d, {"load.y.moving_mass_kg": 3.5})) != config_sha256(d)
    # a TOML dotted key inside [load] is the same table
    assert load_config(write(tmp_path, "[load]\ny.moving_mass_kg = 4.5\n")) == c


@pytest.mark.parametrize(
    "text, needle",
    [
        (
            "[load.z]\nmoving_mass_kg = 1.0\n",
            "unknown section [load.z] (expected [load.x], [load.y])",
        ),
        ("load = 5\n", "[load] must be a table"),
        ("[load]\nx = 3\n", "[load.x] must be a table"),
        ("[load.y]\nmoving_mas_kg = 1.0\n", "unknown key load.y.moving_mas_kg"),
        (
            "[load.y]\nmoving_mass_kg = -1.0\n",
            "load.y.moving_mass_kg must be between 0 and 1000 kg",
        ),
        ("[load.x]\nscrew_efficiency = 1.2\n", "load.x.screw_efficiency must be > 0 and <= 1"),
        (
            "[load.x]\nencoder_counts_per_rev = 2.5\n",
            "load.x.encoder_counts_per_rev must be an integer",
        ),
        ("[motor]\nresistance_ohm = 0\n", "motor.resistance_ohm must be > 0"),
        ("[motor]\nrotor_teeth = 0\n", "motor.rotor_teeth must be between 1 and 1000"),
        ("[motor]\nrotor_inertia_kg_m2 = 1e-300\n", None),  # tiny but positive: in range
        ('[drive]\nchopper = "pwm"\n', "drive.chopper must be one of 'averaged', 'hysteresis'"),
        ("[drive]\nsupply_v = 0.5\n", "drive.supply_v must be between 1 and 1000 V"),
        (
            "[planning]\ntorque_safety_factor = 0.5\n",
            "planning.torque_safety_factor must be between 1",
        ),
        ("[simulation]\nmotor_time_step_s = 4e-5\n", "at most half of drive.current_loop_tau_s"),
        ("[simulation]\nmotor_long_step_s = 5e-6\n", "motor_long_step_s must be 0"),
    ],
)
def test_bad_motor_and_load_values_name_their_key(tmp_path, text, needle):
    if needle is None:
        load_config(write(tmp_path, text))
        return
    with pytest.raises(ConfigError) as err:
        load_config(write(tmp_path, text))
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_unknown_dotted_overrides_are_refused():
    c = load_config(None)
    for key in ("load.z.moving_mass_kg", "load.moving_mass_kg", "load.x", "load.y.nope"):
        with pytest.raises(ConfigError, match="unknown key"):
            config_with(c, {key: 1.0})


def test_a_group_member_left_out_is_a_missing_key():
    d = config_to_dict(load_config(None))
    del d["load"]["y"]
    with pytest.raises(ConfigError, match=r"missing key load.y.moving_mass_kg"):
        config_from_dict(d, defaults=False)


def test_every_numeric_key_has_a_physical_range_and_every_string_its_choices():
    from codegen import config as cfg

    sections = list(cfg._SECTION_TYPES.values()) + [
        member for _, member, _ in cfg._GROUP_TYPES.values()
    ]
    for cls in sections:
        for f in dataclasses.fields(cls):
            kinds = ("range",) if f.type in ("int", "float") else ("choices", "pattern")
            assert any(k in f.metadata for k in kinds), f"{cls.__name__}.{f.name}"


# ---------------------------------------------------------------- the parsed TOML's cache

TOML_DOCS = [
    DEFAULT_TOML.read_text(encoding="utf-8"),
    '[geometry]\nrows_per_tray = 3\n[load.x]\nmoving_mass_kg = 1.5e-3\n[a]\nb = [1, -0.0, "c"]\n',
    "",
]


@pytest.fixture
def toml_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path / "xdg" / "pickarm" / "toml"


@pytest.mark.parametrize("text", TOML_DOCS)
def test_a_parsed_document_is_kept_and_read_back_as_tomllib_parses_it(toml_cache, text):
    import tomllib

    from codegen.config import parse_toml

    want = tomllib.loads(text)
    assert parse_toml(text) == want  # parsed and stored
    entries = list(toml_cache.iterdir())
    assert len(entries) == 1
    again = parse_toml(text)  # read back
    assert again == want and json.dumps(again) == json.dumps(want)  # types and order kept
    if "a" in want:  # a negative zero stays negative
        assert math.copysign(1.0, again["a"]["b"][1]) == -1.0


def test_a_damaged_toml_entry_is_a_miss_and_replaced(toml_cache):
    from codegen.config import parse_toml

    text = TOML_DOCS[1]
    want = parse_toml(text)
    (entry,) = toml_cache.iterdir()
    sound = entry.read_bytes()
    head, _, payload = sound.partition(b"\n")
    for damaged in (
        sound[:-3],  # truncated
        head + b"\n" + payload.replace(b"3", b"4"),  # the same length, another value
        b"",  # empty
        head + b"\n[1, 2]",  # not the payload the header names
    ):
        entry.write_bytes(damaged)
        assert parse_toml(text) == want
        assert entry.read_bytes() == sound  # parsed again and stored anew


def test_a_document_json_cannot_hold_is_parsed_every_time(toml_cache):
    import datetime

    from codegen.config import parse_toml

    for text, key in (("d = 1979-05-27\n", "d"), ("x = inf\n", "x"), ("y = nan\n", "y")):
        got = parse_toml(text)[key]
        assert isinstance(got, datetime.date) or not math.isfinite(got)
    assert not toml_cache.exists() or not list(toml_cache.iterdir())


def test_an_unwritable_toml_cache_only_costs_the_parse(tmp_path, monkeypatch):
    from codegen.config import parse_toml

    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    assert parse_toml(TOML_DOCS[1])["geometry"] == {"rows_per_tray": 3}


def test_invalid_toml_is_refused_whatever_the_cache_holds(toml_cache, tmp_path):
    bad = write(tmp_path, "[geometry\nrows_per_tray = 3\n")
    for _ in range(2):
        with pytest.raises(ConfigError, match="is not valid TOML"):
            load_config(bad)
    assert not toml_cache.exists() or not list(toml_cache.iterdir())
