"""Configuration: every user setting, validated, as a frozen dataclass tree.

The TOML format is described in ``docs/architecture.md``.  The shipped
``codegen/default.toml`` holds the paper's values (and, for the dynamic motor
model, a real motor's datasheet figures); a user file may set any subset of its
keys and the rest keep their default.  Sections are flat tables of scalars,
except ``[load.x]`` and ``[load.y]``, one table per axis under ``load``.  Unknown sections or keys
(typos), wrong types, non-finite numbers and out-of-range values raise
:class:`~codegen.errors.ConfigError` with a one-line message naming the key.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

from codegen import cache
from codegen.drives import DRIVE_PROFILES
from codegen.errors import ConfigError, PickarmError
from codegen.files import MAX_CONFIG_BYTES, read_input_text
from codegen.table import SHAPES

#: Planning methods: whole pulses from the exact position law, the paper's
#: arithmetic (Table 7), or the blended move without the stop at the tray mouth
#: (codegen.plan.blended).
METHODS = ("exact", "paper", "blended")
#: planning.method's choices: a method, or "auto", the fastest method whose
#: tables pass the motor check (codegen.plan.motor_gate; without the check, the
#: fastest: codegen.plan.planner.method_plans).
METHOD_CHOICES = (*METHODS, "auto")
#: What the planner does with the motor model's check of its tables
#: (codegen.plan.motor_gate): refuse or re-plan a failing table, warn, or skip it.
MOTOR_CHECKS = ("enforce", "warn", "off")

#: Chopper models of the stepper drive (``drive.chopper``): the cycle-averaged
#: bridge, or the switching hysteresis bridge (codegen.motor.stepper).
CHOPPERS = ("averaged", "hysteresis")

#: python-can's own interfaces (python-can 4.6.1, ``can.interfaces.BACKENDS``;
#: tests/can check the list against the installed package): ``[can] interface``.
CAN_INTERFACES = (
    "canalystii",
    "cantact",
    "etas",
    "gs_usb",
    "iscan",
    "ixxat",
    "kvaser",
    "neousys",
    "neovi",
    "nican",
    "nixnet",
    "pcan",
    "robotell",
    "seeedstudio",
    "serial",
    "slcan",
    "socketcan",
    "socketcand",
    "systec",
    "udp_multicast",
    "usb2can",
    "vector",
    "virtual",
)

#: The simulated plants (``simulation.plant``, ``pickarm simulate --plant``):
#: the kinematic gantry (a step per pulse) or the dynamic one (a stepper-motor
#: model per axis).  runner.plant.plants.PLANTS maps each to its class.
PLANTS = ("kinematic", "dynamic")

#: The axes that have a ``[load.<axis>]`` section.
LOAD_AXES = ("x", "y")

#: The upper bound on ``planning.sections``: far above the 255 a PLC table
#: holds, so that planning can be studied on finer divisions, and low enough
#: that a plan stays a matter of seconds (10,000 sections: about 5 s and
#: 0.2 GB here, docs/benchmarks.md).
MAX_PLANNED_SECTIONS = 10_000


#: The fastest a hysteresis chopper may switch (``drive.chopper_band_a``
#: against the supply and the inductance): stepper drives chop at 20-40 kHz
#: (default.toml's drive section), power bridges at a few hundred kHz at most;
#: 1 MHz bounds the dynamic model's work at 2 million switching steps per
#: simulated second and phase, besides its fixed time step.
MAX_CHOPPER_HZ = 1e6


@dataclass(frozen=True)
class Range:
    """The values a numeric key may take: a physical range, so that a typo
    such as ``1e-300`` for ``1e-3`` is refused before any work instead of
    overflowing a solver.  ``unit`` is printed after the bounds."""

    low: float
    high: float
    unit: str = ""
    low_open: bool = False
    high_open: bool = False

    def contains(self, v: float) -> bool:
        above = v > self.low if self.low_open else v >= self.low
        below = v < self.high if self.high_open else v <= self.high
        return above and below

    def describe(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if not self.low_open and not self.high_open:
            return f"must be between {self.low:g} and {self.high:g}{unit}"
        low = f"> {self.low:g}" if self.low_open else f">= {self.low:g}"
        high = f"< {self.high:g}" if self.high_open else f"<= {self.high:g}"
        return f"must be {low} and {high}{unit}"


def _key(
    low: float, high: float, unit: str = "", *, low_open: bool = False, high_open: bool = False
) -> Any:
    """A numeric configuration key and its range (its type is the annotation)."""
    return field(metadata={"range": Range(low, high, unit, low_open, high_open)})


def _choice(choices: tuple[str, ...]) -> Any:
    """A string configuration key that takes one of ``choices``."""
    return field(metadata={"choices": choices})


@dataclass(frozen=True)
class Pattern:
    """The text a free string key may hold (a name of the user's hardware,
    such as a CAN channel): ``regex`` must match all of it."""

    regex: str
    describe: str

    def contains(self, text: str) -> bool:
        return re.fullmatch(self.regex, text) is not None


def _text(regex: str, describe: str) -> Any:
    """A free string configuration key whose whole value matches ``regex``."""
    return field(metadata={"pattern": Pattern(regex, describe)})


#: A CAN channel as python-can's interfaces name them (can0, PCAN_USBBUS1, 0, a
#: virtual channel's name, a serial device such as /dev/ttyACM0@115200).
def _channel() -> Any:
    return _text(r"[A-Za-z0-9_.:/@-]{1,64}", "1-64 letters, digits or _.:/@-")


@dataclass(frozen=True)
class Geometry:
    """Figure 4 and Table 2: the pick point is the tray bottom centre, the origin."""

    tray_mouth_height_m: float = _key(0.0, 1.0, "m", low_open=True)
    arc_rise_m: float = _key(-1.0, 1.0, "m")  # the sign is the planner's question (codegen.plan)
    drop1_x_m: float = _key(0.0, 5.0, "m", low_open=True)
    drop2_x_m: float = _key(0.0, 5.0, "m", low_open=True)
    rows_per_tray: int = _key(1, 1000)


@dataclass(frozen=True)
class Motion:
    """Section 3.1 limits and the section 5.3 motor start time."""

    start_stop_speed_rpm: float = _key(0.01, 10_000.0, "r/min")
    max_speed_rpm: float = _key(0.01, 10_000.0, "r/min")
    max_accel_m_s2: float = _key(1e-4, 100.0, "m/s^2")
    motor_start_time_s: float = _key(0.0, 10.0, "s")


@dataclass(frozen=True)
class Drive:
    """Stepper and ball screw (section 3.1), and the stepper drive that the
    dynamic motor model needs (supply, current setting, chopper)."""

    steps_per_rev: int = _key(1, 10_000)
    microstepping: int = _key(1, 256)
    lead_m: float = _key(1e-4, 1.0, "m")
    supply_v: float = _key(1.0, 1000.0, "V")
    current_a: float = _key(0.0, 100.0, "A", low_open=True)
    chopper: str = _choice(CHOPPERS)
    current_loop_tau_s: float = _key(1e-6, 1e-2, "s")
    chopper_band_a: float = _key(0.0, 10.0, "A", low_open=True)
    profile: str = _choice(tuple(DRIVE_PROFILES))
    command_filter_s: float = _key(1e-5, 0.1, "s")
    anti_resonance_n_m_s: float = _key(0.0, 10.0, "N m s/rad")

    @property
    def steps_per_m(self) -> float:
        """Pulses per metre of travel (eq. 20: 100 cm/m x 200 pulses/cm)."""
        return self.steps_per_rev * self.microstepping / self.lead_m


@dataclass(frozen=True)
class Motor:
    """A two-phase hybrid stepper, as its datasheet gives it.  The torque
    constant follows from the holding torque with both phases at the rated
    current: ``Km = holding_torque / (sqrt(2) rated_current)``."""

    resistance_ohm: float = _key(0.0, 1000.0, "ohm", low_open=True)
    inductance_h: float = _key(0.0, 1.0, "H", low_open=True)
    holding_torque_n_m: float = _key(0.0, 100.0, "N m", low_open=True)
    rated_current_a: float = _key(0.0, 100.0, "A", low_open=True)
    rotor_teeth: int = _key(1, 1000)
    detent_torque_n_m: float = _key(0.0, 10.0, "N m")
    rotor_inertia_kg_m2: float = _key(0.0, 0.1, "kg m^2", low_open=True)

    @property
    def km_n_m_per_a(self) -> float:
        """Torque constant (= back-EMF constant in V s/rad) per phase."""
        return self.holding_torque_n_m / (math.sqrt(2.0) * self.rated_current_a)


@dataclass(frozen=True)
class LoadAxis:
    """What one axis's motor drives: the ball screw and the moving mass.
    Torques and damping are at the motor shaft."""

    moving_mass_kg: float = _key(0.0, 1000.0, "kg")
    screw_diameter_m: float = _key(0.0, 0.2, "m", low_open=True)
    screw_length_m: float = _key(0.0, 5.0, "m", low_open=True)
    screw_efficiency: float = _key(0.0, 1.0, low_open=True)
    friction_torque_n_m: float = _key(0.0, 100.0, "N m")
    viscous_damping_n_m_s: float = _key(0.0, 10.0, "N m s/rad")
    oscillation_damping_n_m_s: float = _key(0.0, 10.0, "N m s/rad")
    encoder_counts_per_rev: int = _key(0, 10_000_000)


@dataclass(frozen=True)
class Load:
    """``[load.x]`` and ``[load.y]``."""

    x: LoadAxis
    y: LoadAxis


@dataclass(frozen=True)
class Planning:
    angular_step_deg: float = _key(0.001, 180.0, "deg", high_open=True)  # <= 180,001 points
    fit_order: int = _key(1, 12)
    fit_intervals: int = _key(1, 10_000)
    sections: int = _key(1, MAX_PLANNED_SECTIONS)
    method: str = _choice(METHOD_CHOICES)
    shape: str = _choice(SHAPES)
    torque_safety_factor: float = _key(1.0, 100.0)
    motor_check: str = _choice(MOTOR_CHECKS)


@dataclass(frozen=True)
class Plc:
    scan_time_s: float = _key(1e-5, 1.0, "s")
    max_pulse_hz: float = _key(1.0, 1e7, "Hz")
    grip_time_s: float = _key(0.0, 60.0, "s")
    release_time_s: float = _key(0.0, 60.0, "s")
    following_window_full_steps: float = _key(0.25, 1000.0, "full steps")


@dataclass(frozen=True)
class Simulation:
    seed: int = _key(0, 2**63 - 1)
    tray_advance_time_s: float = _key(0.0, 60.0, "s")
    motor_time_step_s: float = _key(1e-7, 1e-4, "s")
    motor_long_step_s: float = _key(0.0, 1e-3, "s")
    plant: str = _choice(PLANTS)


@dataclass(frozen=True)
class Can:
    """The CAN buses of the soft PLC (runner/can): the host's bus (the
    implement bus of plc/can/pickarm.dbc) and the CiA 402 drives' bus, which
    is a bus of its own because a SYNC cycle of two drives does not fit 250
    kbit/s (docs/can.md)."""

    interface: str = _choice(CAN_INTERFACES)
    channel: str = _channel()
    bitrate: int = _key(10_000, 1_000_000, "bit/s")
    drive_interface: str = _choice(CAN_INTERFACES)
    drive_channel: str = _channel()
    drive_bitrate: int = _key(10_000, 1_000_000, "bit/s")
    sync_period_s: float = _key(2.5e-4, 0.1, "s")


@dataclass(frozen=True)
class Config:
    geometry: Geometry
    motion: Motion
    drive: Drive
    planning: Planning
    plc: Plc
    simulation: Simulation
    motor: Motor
    load: Load
    can: Can

    @property
    def steps_per_m(self) -> float:
        return self.drive.steps_per_m

    @property
    def start_stop_speed_m_s(self) -> float:
        """Start-stop speed in m/s: r/min / 60 x lead (100 r/min -> 0.016667 m/s)."""
        return self.motion.start_stop_speed_rpm / 60.0 * self.drive.lead_m

    @property
    def max_speed_m_s(self) -> float:
        """Maximum speed in m/s (600 r/min -> 0.1 m/s)."""
        return self.motion.max_speed_rpm / 60.0 * self.drive.lead_m


_SECTION_TYPES = {
    "geometry": Geometry,
    "motion": Motion,
    "drive": Drive,
    "planning": Planning,
    "plc": Plc,
    "simulation": Simulation,
    "motor": Motor,
    "can": Can,
}

#: Sections that hold one sub-table per member (``[load.x]``, ``[load.y]``):
#: name -> (record of the group, record of each member, member names).
_GROUP_TYPES = {"load": (Load, LoadAxis, LOAD_AXES)}

#: Every top-level name of the document, in the order of the dataclass.
_TOP_LEVEL = tuple(_SECTION_TYPES) + tuple(_GROUP_TYPES)


def _name(key: str) -> str:
    """A key or section name as an error shows it: quoted when it holds
    anything but letters, digits, ``_`` and ``-`` (a trailing space, a tab,
    a control character would print invisibly)."""
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else repr(key)


def _shown(value: Any) -> str:
    """A value as the error shows it: its repr, cut to one short line."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _coerce(key: str, value: Any, kind: str) -> Any:
    """Check the TOML type of one value; ints are accepted where a float is due."""
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"config: {key} must be a number, got {_shown(value)}")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise ConfigError(f"config: {key} must be finite, got {_shown(value)}")
        return number
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"config: {key} must be an integer, got {_shown(value)}")
        return value
    if not isinstance(value, str):
        raise ConfigError(f"config: {key} must be a string, got {_shown(value)}")
    return value


def _build_section(name: str, values: dict[str, Any], cls: type | None = None) -> Any:
    """One flat section ``name`` (dotted for a group member, ``load.x``)."""
    cls = cls or _SECTION_TYPES[name]
    known = {f.name: f for f in dataclasses.fields(cls)}
    for key in values:
        if key not in known:
            raise ConfigError(f"config: unknown key {name}.{_name(key)}")
    kwargs = {}
    for fname, f in known.items():
        key = f"{name}.{fname}"
        if fname not in values:
            raise ConfigError(f"config: missing key {key}")
        value = _coerce(key, values[fname], cast(str, f.type))
        if "range" in f.metadata and not f.metadata["range"].contains(value):
            raise ConfigError(
                f"config: {key} {f.metadata['range'].describe()}, got {_shown(value)}"
            )
        if "pattern" in f.metadata and not f.metadata["pattern"].contains(value):
            raise ConfigError(
                f"config: {key} must be {f.metadata['pattern'].describe}, got {_shown(value)}"
            )
        if "choices" in f.metadata and value not in f.metadata["choices"]:
            choices = ", ".join(repr(c) for c in f.metadata["choices"])
            raise ConfigError(f"config: {key} must be one of {choices}, got {_shown(value)}")
        kwargs[fname] = value
    return cls(**kwargs)


def _check_cross(config: Config) -> None:
    """Constraints that involve more than one key."""
    if config.motion.start_stop_speed_rpm >= config.motion.max_speed_rpm:
        raise ConfigError(
            "config: motion.start_stop_speed_rpm must be below motion.max_speed_rpm, got "
            f"{config.motion.start_stop_speed_rpm:g} >= {config.motion.max_speed_rpm:g}"
        )
    if config.planning.fit_intervals < config.planning.fit_order:
        raise ConfigError(
            "config: planning.fit_intervals must be >= planning.fit_order (a fit needs "
            f"more samples than its order), got {config.planning.fit_intervals} < "
            f"{config.planning.fit_order}"
        )
    electrical_s = config.motor.inductance_h / config.motor.resistance_ohm
    if config.simulation.motor_time_step_s > electrical_s / 2:
        raise ConfigError(
            "config: simulation.motor_time_step_s must be at most half of the phase's "
            "electrical time constant motor.inductance_h / motor.resistance_ohm (the "
            f"integrator must resolve it), got {config.simulation.motor_time_step_s:g} > "
            f"{electrical_s:g} / 2"
        )
    if config.drive.chopper == "hysteresis":
        # the bridge switches each time the current crosses its band: at standstill
        # about every L * band / V, up and down; the integrator lands on each switch
        switching_hz = config.drive.supply_v / (
            2.0 * config.motor.inductance_h * config.drive.chopper_band_a
        )
        if switching_hz > MAX_CHOPPER_HZ:
            raise ConfigError(
                "config: drive.chopper_band_a is too narrow for the hysteresis chopper: "
                f"the bridge would switch at about {switching_hz:.3g} Hz (drive.supply_v / "
                f"(2 motor.inductance_h drive.chopper_band_a)), above {MAX_CHOPPER_HZ:g} Hz; "
                f"got {config.drive.chopper_band_a:g} A"
            )
    if config.simulation.motor_time_step_s > config.drive.current_loop_tau_s / 2:
        raise ConfigError(
            "config: simulation.motor_time_step_s must be at most half of "
            "drive.current_loop_tau_s (the integrator must resolve the current loop), got "
            f"{config.simulation.motor_time_step_s:g} > {config.drive.current_loop_tau_s:g} / 2"
        )
    long = config.simulation.motor_long_step_s
    if 0 < long < config.simulation.motor_time_step_s:
        raise ConfigError(
            "config: simulation.motor_long_step_s must be 0 (the fixed-step RK4) or at least "
            f"simulation.motor_time_step_s, got {long:g} < "
            f"{config.simulation.motor_time_step_s:g}"
        )
    _check_drive_profile(config)


def _check_drive_profile(config: Config) -> None:
    """The drive's settings within what its profile's maker states."""
    d = config.drive
    p = DRIVE_PROFILES[d.profile]
    where = f"drive.profile {d.profile!r} ({p.what})"
    if d.microstepping not in p.microstepping:
        raise ConfigError(
            f"config: drive.microstepping = {d.microstepping} is not a setting of {where}: "
            + ", ".join(str(m) for m in p.microstepping)
        )
    for key, value, (low, high), unit in (
        ("supply_v", d.supply_v, p.supply_v, "V"),
        ("current_a", d.current_a, p.current_a, "A"),
    ):
        if not low <= value <= high:
            raise ConfigError(
                f"config: drive.{key} = {value:g} {unit} is outside {where}: {low:g}-{high:g} {unit}"
            )
    if d.anti_resonance_n_m_s > 0 and not p.anti_resonance:
        raise ConfigError(
            f"config: drive.anti_resonance_n_m_s must be 0 with {where}: it has no anti-resonance"
        )
    if p.interpolates and d.chopper == "hysteresis":
        raise ConfigError(
            f"config: drive.chopper 'hysteresis' cannot model {where}: use 'averaged'"
        )
    if not p.current_fed and d.supply_v / d.current_a < config.motor.resistance_ohm:
        raise ConfigError(
            f"config: {where} needs drive.supply_v / drive.current_a >= motor.resistance_ohm "
            f"(the series resistor), got {d.supply_v / d.current_a:g} ohm"
        )


def _check_channels(config: Config) -> None:
    """Values the PLC's I/O map carries in a narrower type (codegen.channels)."""
    from codegen.channels import check_config

    check_config(config)


def _copy(base: dict[str, Any]) -> dict[str, Any]:
    """Sections (and a group's member sections) copied one level deep."""
    out = {}
    for name, values in base.items():
        if name in _GROUP_TYPES:
            out[name] = {m: dict(v) for m, v in values.items()}
        else:
            out[name] = dict(values)
    return out


def _catalogue_motor(values: dict[str, Any]) -> dict[str, Any]:
    """``[motor]`` as a document gives it, with ``model`` resolved: the seven
    figures of that catalogue motor (:mod:`codegen.motors`).  A figure set
    beside ``model`` is refused: one of the two would be silently ignored."""
    from codegen.motors import CATALOGUE

    model = values["model"]
    beside = sorted(k for k in values if k != "model")
    if beside:
        raise ConfigError(
            f"config: motor.model takes every motor figure from the catalogue; drop "
            f"motor.{beside[0]} or motor.model"
        )
    if not isinstance(model, str):
        raise ConfigError(f"config: motor.model must be a string, got {_shown(model)}")
    if model not in CATALOGUE:
        choices = ", ".join(repr(c) for c in CATALOGUE)
        raise ConfigError(f"config: motor.model must be one of {choices}, got {_shown(model)}")
    return CATALOGUE[model].motor_keys()


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    merged = _copy(base)
    for name, values in over.items():
        if name not in _TOP_LEVEL:
            raise ConfigError(f"config: unknown section [{_name(name)}]")
        if not isinstance(values, dict):
            raise ConfigError(f"config: [{name}] must be a table, got {_shown(values)}")
        if name in _GROUP_TYPES:
            members = _GROUP_TYPES[name][2]
            group = merged.setdefault(name, {})
            for member, member_values in values.items():
                label = f"{name}.{_name(member)}"
                if member not in members:
                    raise ConfigError(
                        f"config: unknown section [{label}] (expected "
                        + ", ".join(f"[{name}.{m}]" for m in members)
                        + ")"
                    )
                if not isinstance(member_values, dict):
                    raise ConfigError(
                        f"config: [{label}] must be a table, got {_shown(member_values)}"
                    )
                group.setdefault(member, {}).update(member_values)
        elif name == "motor" and "model" in values:
            merged[name] = _catalogue_motor(values)
        else:
            merged.setdefault(name, {}).update(values)
    return merged


def _build_group(name: str, values: dict[str, Any]) -> Any:
    group_cls, member_cls, members = _GROUP_TYPES[name]
    return group_cls(
        **{m: _build_section(f"{name}.{m}", values.get(m, {}), member_cls) for m in members}
    )


def _default_dict() -> dict[str, Any]:
    """The shipped defaults as parsed TOML, a copy the caller may change."""
    return _copy(_parsed_defaults())


@functools.cache
def _parsed_defaults() -> dict[str, Any]:
    # Parsed once a process: loading the defaults merges them over themselves.
    # Package data beside this module (pyproject.toml); read as a plain file, since
    # importlib.resources costs ~6 ms of start-up and pickarm is never zipped
    text = (Path(__file__).parent / "default.toml").read_text(encoding="utf-8")
    return parse_toml(text)


#: The parsed documents' entries (:func:`parse_toml`): bumped with their form.
_TOML_MAGIC = "pickarm-toml-1"


def parse_toml(text: str) -> dict[str, Any]:
    """``tomllib.loads(text)``, kept in the ``toml`` cache as JSON under a key
    of the text (and the Python that parsed it): a warm start reads the
    document without importing tomllib and parsing it, some milliseconds
    of every run.  A document JSON cannot hold exactly (dates, inf, nan) is
    parsed every time; an entry that does not check out
    (:func:`codegen.cache.load_verified`) or decode to a table is a miss.
    Raises what ``tomllib.loads`` raises."""
    key = hashlib.sha256(f"{_TOML_MAGIC}\0{sys.version}\0{text}".encode()).hexdigest()[:32]
    entry = cache.cache_dir("toml") / f"{key}.json"
    payload = cache.load_verified(entry, _TOML_MAGIC, key)
    if payload is not None:
        try:
            doc = json.loads(payload)
        except ValueError:
            doc = None
        if isinstance(doc, dict):
            cache.mark_used(entry)
            return doc
    # start-up: tomllib (and datetime) only for a document not parsed before
    import tomllib

    doc = tomllib.loads(text)
    try:
        stored = json.dumps(doc, allow_nan=False, separators=(",", ":")).encode("utf-8")
    except (TypeError, ValueError):  # a date, inf or nan: JSON would not give it back
        return doc
    if json.loads(stored) == doc and cache.store_verified(entry, _TOML_MAGIC, key, stored):
        cache.prune(entry.parent, cache.LIMITS["toml"])
    return doc


def config_from_dict(d: dict[str, Any], *, defaults: bool = True) -> Config:
    """Validate a parsed TOML document; missing keys take the shipped defaults
    unless ``defaults`` is False."""
    if not isinstance(d, dict):
        raise ConfigError("config: the document must be a table")
    base = _default_dict() if defaults else {name: {} for name in _TOP_LEVEL}
    merged = _merge(base, d)
    sections = {name: _build_section(name, merged.get(name, {})) for name in _SECTION_TYPES}
    sections.update({name: _build_group(name, merged.get(name, {})) for name in _GROUP_TYPES})
    config = Config(**sections)
    _check_cross(config)
    _check_channels(config)
    return config


def load_config(path: str | Path | None = None) -> Config:
    """Read a TOML file (None: the shipped ``codegen/default.toml``)."""
    if path is None:
        return config_from_dict(_default_dict())

    path = Path(path)
    try:
        text = read_input_text(path, MAX_CONFIG_BYTES)
    except PickarmError as exc:
        raise ConfigError(f"config: {exc}") from None
    try:  # tomllib.TOMLDecodeError is a ValueError
        doc = parse_toml(text)
    except RecursionError:
        raise ConfigError(f"config: {path} nests tables or arrays too deeply") from None
    except (ValueError, TypeError, OverflowError) as exc:  # any other refusal of the parser
        raise ConfigError(f"config: {path} is not valid TOML: {exc}") from None
    return config_from_dict(doc)


def config_to_dict(config: Config) -> dict[str, dict[str, Any]]:
    """The configuration as plain TOML-shaped data: sections of scalars, and a
    group's member sections (``{"load": {"x": {...}, "y": {...}}}``)."""
    return {name: dataclasses.asdict(getattr(config, name)) for name in _TOP_LEVEL}


def config_with(config: Config, overrides: dict[str, Any] | None = None, **planning: Any) -> Config:
    """A validated copy with some keys changed.

    ``overrides`` maps dotted keys (``"motion.max_speed_rpm"``, or
    ``"load.y.moving_mass_kg"`` in a group's member section, or
    ``"motor.model"``, a motor of :mod:`codegen.motors`) to values;
    keyword arguments are shortcuts for ``planning.*`` (``sections=20``,
    ``method="paper"``).  ``None`` values are ignored, so CLI options that were
    not given can be passed straight through.
    """
    d = config_to_dict(config)
    items = dict(overrides or {})
    items.update({f"planning.{k}": v for k, v in planning.items()})
    if items.get("motor.model") is not None:
        d["motor"] = {}  # the catalogue gives every figure; one set beside it is refused
    for dotted, value in items.items():
        if value is None:
            continue
        section, _, key = dotted.partition(".")
        target = d.get(section)
        if section in _GROUP_TYPES:
            member, _, key = key.partition(".")
            assert target is not None  # every group is a section of d
            target = target.get(member) if member in _GROUP_TYPES[section][2] else None
        if target is None or not key:
            raise ConfigError(f"config: unknown key {dotted}")
        target[key] = value
    return config_from_dict(d, defaults=False)


def canonical_config_bytes(config: Config) -> bytes:
    """A stable serialisation: JSON, sorted keys, no spaces, floats as repr.
    ``planning.motor_check`` is left out: it decides whether the planner lets
    a table out, not what the table holds (a re-planned table's configuration
    carries the limits it changed), so the mode leaves a table's hash alone."""
    d = config_to_dict(config)
    d["planning"] = {k: v for k, v in d["planning"].items() if k != "motor_check"}
    return json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("ascii")


def config_sha256(config: Config) -> str:
    """Hex SHA-256 of :func:`canonical_config_bytes` (the ST header carries it)."""
    return hashlib.sha256(canonical_config_bytes(config)).hexdigest()
