"""One axis of the dynamic plant: a two-phase hybrid stepper, its chopper drive
and the ball-screw load, driven by step/direction edges.

This is the Python reference of the dynamic model (docs/motor-model.md).
Its per-step path uses only :mod:`math`, so the dynamic plant built on it
(runner/plant/dynamic.py) and the C twin that must match it
(codegen/motor/csim/stepper.c) need nothing else.

Motor (the form Simscape Electrical documents for its Stepper Motor block,
``Nr`` rotor teeth, rotor angle ``theta`` in mechanical radians, speed ``w``)::

    L di_A/dt = v_A - R i_A - e_A,    e_A = -Km w sin(Nr theta)
    L di_B/dt = v_B - R i_B - e_B,    e_B =  Km w cos(Nr theta)
    Te = -Km i_A sin(Nr theta) + Km i_B cos(Nr theta) - Td sin(4 Nr theta)
    J dw/dt = Te - B w - D (w - w_f) - Tc sat(w / W_F) - T_g(w),    dtheta/dt = w
    dc_f/dt = (c - c_f) / tau_f,    w_f = (c - c_f) / tau_f * (pi/2) / Nr

Oscillation damping ``D`` acts on the rotor's speed relative to the field's:
``c`` is the drive's command (full steps), ``c_f`` its first-order filtered
copy, ``w_f`` the filtered command's speed.  At a constant commanded speed it
takes no power from the mean motion; about a held step it is ``-D w``
(docs/motor-model.md, "Oscillation damping").  An interpolating drive
(``interpolate``) sets its current reference from ``c_f`` instead of the
microstep table; the L/R drive (chopper ``lr``) is the supply through a series
resistance ``series_ohm``, the back-EMF left in the loop.

Sign and phase convention: positive ``theta`` and ``w`` are the axis's +
direction (a forward pulse); the electrical angle is ``Nr theta``.  With the
phase currents ``i_A = I cos(a)``, ``i_B = I sin(a)`` the torque is
``Km I sin(a - Nr theta) - Td sin(4 Nr theta)``: the rotor is pulled towards
``Nr theta = a``, and the back-EMF (the same ``Km`` in V s/rad) makes
``e_A i_A + e_B i_B = w (Te + Td sin(4 Nr theta))``, so the electrical power
that the back-EMF absorbs is exactly the mechanical power of the magnet
torque (the energy test checks this).  The detent term has one full step of
period and no potential bias: its stable points are ``Nr theta = k pi / 2``.

Drive.  The reference vector is the sine-cosine table of a microstepping
driver, ``a_n = pi/4 + n pi / (2 m)`` for microstep count ``n`` and
microstepping ``m``, with amplitude ``sqrt(2) I_set``: at ``m = 1`` that is the
two-phase-on full step (each phase at ``+-I_set``), so the holding torque at the
rated current, ``sqrt(2) Km I_rated``, is the datasheet's (both phases on), and
every microstep position has the same torque.  ``I_set`` is thus the phase
current of the full-step positions (the RMS setting of a sine-cosine drive).
One microstep is ``pi / (2 m)`` electrical; one full step is ``pi / (2 Nr)``
mechanical.  The position in full steps is ``(Nr theta - pi/4) / (pi/2)`` and
the command ``n / m``; lag = command - position.  The field the drive applies
follows ``c_f`` on an interpolating drive and ``n / m`` otherwise: the *field
lag* (field - position) is what decides synchronism (slip, pull-out, pull-in,
the replays), while the lag behind the pulse count (what an encoder's
following error sees) includes the filter's delay of about rate x tau_f.

Two choppers:

* ``averaged`` (default): the cycle-averaged bridge, a current source whose
  voltage is limited by the supply.  The bridge asks for
  ``R i_ref + e + L (i_ref - i) / tau`` (hold the reference against the
  resistance and the back-EMF, and correct an error with the time constant
  ``tau`` of a chopper switching at tens of kHz) and gets it clamped to
  ``[-V, V]``.  While the clamp is off the current follows its reference within
  ``tau``; at speed the back-EMF and the inductance eat the voltage, the
  current falls short of its reference and so does the torque.
* ``hysteresis``: the switching bridge.  Each phase sees ``+V`` or ``-V`` (fast
  decay): ``+V`` until its current rises ``band / 2`` above the reference, then
  ``-V`` until it falls ``band / 2`` below.  Switching instants are located
  within the integration step (linear interpolation of the band crossing, then
  the step redone to it), so the chopping frequency is the band's, not the
  time step's.

Load (``T_g`` and ``Tc``).  Coulomb friction ``Tc`` is regularised linearly
within ``W_F`` (:data:`FRICTION_WIDTH_RAD_S`) of standstill, far below any
stepping speed, so the ODE stays smooth enough for a fixed-step integrator.
Gravity on a vertical axis acts through the screw: ``G = m g lead / (2 pi)``
at the shaft, divided by the screw's efficiency when the motor lifts (power
flows motor to load) and multiplied by it when the load descends (the load
drives the screw), blended across the same ``W_F`` band.

Integrators (docs/motor-model.md, "Integrator").  The reference
(``long_step_s = 0``, and the hysteresis bridge always): classic RK4 at a
fixed step ``h <= time_step_s``, with every step event (a pulse's edge, a
reference change) and every chopper switch on a step boundary, so each step
integrates a smooth right-hand side (but for the corners of the averaged
bridge's voltage clamp and of the friction band, which lower the order of the
position error, not the energy balance's).  Why not an implicit or
symplectic scheme: the system is driven and dissipative, so a symplectic
method's advantage (bounded energy error over long free runs) does not
apply, and the one stiff part is linear.  The exponential integrator
(``long_step_s > 0``, the default): that stiff part, each phase's current
decaying at ``(R + lt) / L`` towards its reference while the bridge is inside
the supply's limits, by ETDRK4 (exact for a constant input), the command
filter exactly, the rest by RK4 at the same stages, at steps up to
``long_step_s``: the mechanics and the step rate set the step, not the
current loop's tau.  After a step of a stepping current chopper's reference
(the bridge slewing at its limit) and in a traced run it takes the fixed
step; an axis at rest is left there (REST_*).  Its error against the
reference is bounded by :data:`LONG_STEP_ERROR_FULL_STEPS` (tested, with
its convergence).  With R = B = 0 and no friction the energy balance (input
work = magnetic + kinetic + detent energy) holds to either's truncation
error.
"""

from __future__ import annotations

import math
from collections.abc import MutableSequence
from dataclasses import dataclass, field

from codegen.config import CHOPPERS, Config
from codegen.drives import DRIVE_PROFILES
from codegen.errors import PickarmError

#: Standstill band of the regularised Coulomb friction and of the gravity
#: efficiency switch, rad/s (0.5 r/min; one full step per second is 0.031 rad/s):
#: wide enough that the friction's slope (Tc / W_F) stays far from stiff at the
#: integration step, narrow enough to be invisible at stepping speeds.
FRICTION_WIDTH_RAD_S = 0.05

#: Standard gravity, m/s^2.
G_N = 9.80665

#: Density of a steel ball screw, kg/m^3.
STEEL_DENSITY = 7850.0

#: The axis on which gravity acts (Y is vertical, up positive).
VERTICAL_AXIS = "y"

#: The bridges the model knows: the configuration's choppers (current-fed)
#: and the L/R voltage drive of the "lr_voltage" drive profile.
MODEL_CHOPPERS = (*CHOPPERS, "lr")

_QUARTER = math.pi / 4.0
_HALF = math.pi / 2.0


@dataclass(frozen=True)
class AxisParams:
    """Everything the model of one axis needs, in SI units at the motor shaft."""

    resistance_ohm: float
    inductance_h: float
    km_n_m_per_a: float  # torque constant = back-EMF constant (V s/rad)
    rotor_teeth: int
    detent_n_m: float
    supply_v: float
    current_a: float  # phase current at the full-step positions
    microstepping: int
    chopper: str = "averaged"
    current_tau_s: float = 5e-5  # averaged chopper's current-error time constant
    band_a: float = 0.2  # hysteresis chopper's band (peak to peak)
    inertia_kg_m2: float = 1e-4  # rotor + screw + reflected moving mass
    viscous_n_m_s: float = 0.0
    coulomb_n_m: float = 0.0
    gravity_n_m: float = 0.0  # m g lead / (2 pi); > 0 pulls towards -axis
    efficiency: float = 1.0  # the screw's, applied to gravity
    time_step_s: float = 1e-5
    rotor_inertia_kg_m2: float = 0.0  # the rotor's share of the inertia (0: not known)
    #: D of the oscillation damping -D (w - w_f) (docs/motor-model.md)
    oscillation_damping_n_m_s: float = 0.0
    #: time constant of the first-order filter of the command (w_f is its rate)
    command_filter_s: float = 1e-3
    #: the reference follows the filtered command (an interpolating drive)
    interpolate: bool = False
    #: an L/R drive's series resistance per phase (chopper "lr")
    series_ohm: float = 0.0
    #: the exponential integrator's longest step (0: the fixed-step RK4
    #: reference at ``time_step_s``); the hysteresis bridge always takes the
    #: fixed step, which its switching instants need
    long_step_s: float = 0.0

    def __post_init__(self) -> None:
        if self.chopper not in MODEL_CHOPPERS:
            raise ValueError(f"unknown chopper {self.chopper!r}")
        if not self.command_filter_s > 0 or self.oscillation_damping_n_m_s < 0:
            raise ValueError("the command filter must be positive, the damping not negative")
        if self.interpolate and self.chopper == "hysteresis":
            raise ValueError("an interpolating drive is modelled with the averaged bridge only")
        if not (
            self.inductance_h > 0
            and self.inertia_kg_m2 > 0
            and self.time_step_s > 0
            and self.rotor_teeth >= 1
            and self.microstepping >= 1
            and self.efficiency > 0
            and self.long_step_s >= 0
        ):
            raise ValueError(
                "inductance, inertia, time step, rotor teeth, microstepping "
                "and efficiency must be positive"
            )

    @property
    def peak_current_a(self) -> float:
        """Amplitude of the sine-cosine reference (one phase on: sqrt(2) I_set)."""
        return math.sqrt(2.0) * self.current_a

    @property
    def holding_torque_n_m(self) -> float:
        """Static torque amplitude at the set current (both phases on)."""
        return self.km_n_m_per_a * self.peak_current_a

    @property
    def full_steps_per_rev(self) -> int:
        return 4 * self.rotor_teeth

    @property
    def rad_per_full_step(self) -> float:
        return _HALF / self.rotor_teeth

    @property
    def rad_per_microstep(self) -> float:
        return self.rad_per_full_step / self.microstepping

    def theta_at(self, full_steps: float) -> float:
        """Rotor angle at a position in full steps (0 = the first full-step position)."""
        return (_QUARTER + full_steps * _HALF) / self.rotor_teeth

    def full_steps_at(self, theta: float) -> float:
        """Position in full steps of the rotor angle ``theta``."""
        return (self.rotor_teeth * theta - _QUARTER) / _HALF

    def electrical_damping_n_m_s(self) -> float:
        """The damping the windings add where the drive leaves the back-EMF
        in the loop (the L/R drive): a rotor swinging at ``w`` about a held
        step drives ``e / R_t`` through each phase's ``R_t = R + R_s``, which
        makes ``-Km^2 w / R_t`` of torque over both phases; at the
        oscillation's frequency the inductance cuts it to ``Km^2 R_t /
        (R_t^2 + (w0 L)^2)``.  A current chopper feeds the back-EMF forward
        and cancels it: 0."""
        if self.chopper != "lr":
            return 0.0
        rt = self.resistance_ohm + self.series_ohm
        w0 = math.sqrt(self.equilibrium_stiffness_n_m_per_rad() / self.inertia_kg_m2)
        xl = w0 * self.inductance_h
        return self.km_n_m_per_a**2 * rt / (rt * rt + xl * xl)

    def damping_ratio(self) -> float:
        """zeta = D / (2 sqrt(K J)) of the oscillation about a held full step,
        with D the oscillation damping, the viscous drag (both act on the
        rotor's speed relative to a field at rest) and the windings'
        (:meth:`electrical_damping_n_m_s`), K the stiffness."""
        k = self.equilibrium_stiffness_n_m_per_rad()
        d = self.oscillation_damping_n_m_s + self.viscous_n_m_s + self.electrical_damping_n_m_s()
        return d / (2.0 * math.sqrt(k * self.inertia_kg_m2))

    def equilibrium_stiffness_n_m_per_rad(self) -> float:
        """dTe/dtheta at a full-step position held at the set current: the
        magnet torque's Nr T_hold less the detent's 4 Nr Td (the full-step
        positions sit on the detent's unstable points)."""
        return self.rotor_teeth * (self.holding_torque_n_m - 4.0 * self.detent_n_m)


def screw_inertia_kg_m2(diameter_m: float, length_m: float) -> float:
    """A solid steel screw: pi rho L d^4 / 32."""
    return math.pi * STEEL_DENSITY * length_m * diameter_m**4 / 32.0


def reflected_inertia_kg_m2(mass_kg: float, lead_m: float) -> float:
    """A moving mass seen at the screw: m (lead / 2 pi)^2."""
    return mass_kg * (lead_m / (2.0 * math.pi)) ** 2


def axis_params(config: Config, axis: str) -> AxisParams:
    """The model of ``axis`` ("x" or "y") from the configuration: the motor of
    ``[motor]``, the drive of ``[drive]`` and the load of ``[load.<axis>]``,
    gravity on the vertical axis.  A motor whose 4 x rotor_teeth full steps
    are not ``drive.steps_per_rev`` cannot be the motor the tables were made
    for, and is refused."""
    m, d, load = config.motor, config.drive, getattr(config.load, axis)
    if 4 * m.rotor_teeth != d.steps_per_rev:
        raise PickarmError(
            f"motor: motor.rotor_teeth = {m.rotor_teeth} makes {4 * m.rotor_teeth} full steps "
            f"per revolution, but drive.steps_per_rev is {d.steps_per_rev}"
        )
    inertia = (
        m.rotor_inertia_kg_m2
        + screw_inertia_kg_m2(load.screw_diameter_m, load.screw_length_m)
        + reflected_inertia_kg_m2(load.moving_mass_kg, d.lead_m)
    )
    gravity = (
        load.moving_mass_kg * G_N * d.lead_m / (2.0 * math.pi) if axis == VERTICAL_AXIS else 0.0
    )
    profile = DRIVE_PROFILES[d.profile]
    return AxisParams(
        resistance_ohm=m.resistance_ohm,
        inductance_h=m.inductance_h,
        km_n_m_per_a=m.km_n_m_per_a,
        rotor_teeth=m.rotor_teeth,
        detent_n_m=m.detent_torque_n_m,
        supply_v=d.supply_v,
        current_a=d.current_a,
        microstepping=d.microstepping,
        chopper=d.chopper if profile.current_fed else "lr",
        current_tau_s=d.current_loop_tau_s,
        band_a=d.chopper_band_a,
        inertia_kg_m2=inertia,
        viscous_n_m_s=load.viscous_damping_n_m_s,
        coulomb_n_m=load.friction_torque_n_m,
        gravity_n_m=gravity,
        efficiency=load.screw_efficiency,
        time_step_s=config.simulation.motor_time_step_s,
        rotor_inertia_kg_m2=m.rotor_inertia_kg_m2,
        oscillation_damping_n_m_s=d.anti_resonance_n_m_s + load.oscillation_damping_n_m_s,
        command_filter_s=d.command_filter_s,
        interpolate=profile.interpolates,
        series_ohm=0.0 if profile.current_fed else d.supply_v / d.current_a - m.resistance_ohm,
        long_step_s=config.simulation.motor_long_step_s,
    )


@dataclass
class AxisState:
    """The state of one axis.  ``n`` is the drive's microstep counter (the
    commanded position), ``sw_a``/``sw_b`` the hysteresis bridges' polarity
    (+1 or -1), ``energy_in_j`` the work the supply has put into the windings
    (integrated with the state when the axis tracks energy), ``cmd_f`` the
    command through the drive's first-order filter (full steps)."""

    t: float = 0.0
    theta: float = 0.0
    omega: float = 0.0
    i_a: float = 0.0
    i_b: float = 0.0
    n: int = 0
    sw_a: int = 1
    sw_b: int = 1
    energy_in_j: float = 0.0
    #: the filtered command (full steps): the field the damping term refers to
    cmd_f: float = 0.0


@dataclass
class Trace:
    """Samples of a run, one per recorded integration step: time, rotor and
    commanded position (full steps), speed (rad/s), phase currents (A) and the
    electromagnetic torque Te (N m, detent included)."""

    t: list[float] = field(default_factory=list)
    pos: list[float] = field(default_factory=list)
    cmd: list[float] = field(default_factory=list)
    #: the drive's effective command (full steps): the field the rotor follows
    field_cmd: list[float] = field(default_factory=list)
    omega: list[float] = field(default_factory=list)
    i_a: list[float] = field(default_factory=list)
    i_b: list[float] = field(default_factory=list)
    torque: list[float] = field(default_factory=list)


@dataclass
class ScanStats:
    """What one axis did over the integration steps since the stats were last
    taken (:meth:`StepperAxis.take_stats`), measured at the end of every RK4
    step: how many steps, the sum of the field lag (the drive's effective
    command - position, full steps: :meth:`StepperAxis.field_full_steps`),
    the largest |field lag|, and the highest and lowest position (full steps).  The
    plant takes them once per scan, so that a run keeps a few numbers per
    scan instead of a sample per integration step, and the metrics still see
    every step's extremes."""

    steps: int = 0
    lag_sum: float = 0.0
    lag_peak: float = 0.0
    pos_max: float = -math.inf
    pos_min: float = math.inf

    def note(self, pos: float, fld: float) -> None:
        """One RK4 step's end: the rotor at ``pos``, the drive's field at
        ``fld`` (full steps); the step count is added by the integrator, per
        pass."""
        lag = fld - pos
        self.lag_sum += lag
        if abs(lag) > self.lag_peak:
            self.lag_peak = abs(lag)
        if pos > self.pos_max:
            self.pos_max = pos
        if pos < self.pos_min:
            self.pos_min = pos


def reference_table(p: AxisParams) -> tuple[tuple[float, float], ...]:
    """(i_A, i_B) references for each microstep of one electrical cycle."""
    m, ipk = p.microstepping, p.peak_current_a
    out = []
    for k in range(4 * m):
        if k % m == 0:  # the full-step positions exactly, +-I_set on both phases
            q = k // m
            out.append(
                (
                    p.current_a * (1.0 if q in (0, 3) else -1.0),
                    p.current_a * (1.0 if q in (0, 1) else -1.0),
                )
            )
        else:
            a = _QUARTER + k * _HALF / m
            out.append((ipk * math.cos(a), ipk * math.sin(a)))
    return tuple(out)


class StepperAxis:
    """One axis: drive, motor and load, advanced through step events.

    ``advance(t1, events)`` integrates from the state's time to ``t1``;
    ``events`` are ``(time, step)`` pairs in time order within that span, each
    one microstep (``step`` +1 forward, -1 backward), as a pulse-train/direction
    output emits them.  A record of every ``record_every``-th integration step
    goes to :attr:`trace` when ``record_every`` is given, with ``stats``
    every step updates :attr:`stats` (:class:`ScanStats`), and ``at_steps``
    (a list or array) receives the rotor's position at every step event.
    """

    def __init__(
        self,
        params: AxisParams,
        start_microsteps: int = 0,
        *,
        load_torque_n_m: float = 0.0,
        track_energy: bool = False,
        record_every: int | None = None,
        stats: bool = False,
        at_steps: MutableSequence[float] | None = None,
    ) -> None:
        self.p = params
        self.refs = reference_table(params)
        self.cycle = len(self.refs)
        ref_a, ref_b = self.refs[start_microsteps % self.cycle]
        self.state = AxisState(
            theta=params.theta_at(start_microsteps / params.microstepping),
            i_a=ref_a,
            i_b=ref_b,
            n=start_microsteps,
            cmd_f=start_microsteps / params.microstepping,
        )
        #: an external load torque (N m, opposing + motion when positive),
        #: settable between calls: the characterisation's brake
        self.load_torque_n_m = float(load_torque_n_m)
        self.track_energy = track_energy
        self.record_every = record_every
        self.trace = Trace() if record_every else None
        self._since_record = 0
        self.substeps = 0
        #: a current chopper whose reference steps at every event: the
        #: exponential integrator takes the fixed step until _fine_until
        self._stepped = (
            params.long_step_s > 0 and params.chopper == "averaged" and not params.interpolate
        )
        self._fine_until = -math.inf
        #: the steps' statistics since the last take_stats(), when asked for
        self.stats = ScanStats() if stats else None
        #: when given, the rotor's position (full steps) at every step event is
        #: appended to it, just before the drive takes the step
        self.at_steps = at_steps

    def take_stats(self) -> ScanStats | None:
        """The statistics since the last call, and a fresh start."""
        out, self.stats = self.stats, ScanStats()
        return out

    # -- positions -------------------------------------------------------------
    def position_full_steps(self) -> float:
        return self.p.full_steps_at(self.state.theta)

    def command_full_steps(self) -> float:
        return self.state.n / self.p.microstepping

    def lag_full_steps(self) -> float:
        return self.command_full_steps() - self.position_full_steps()

    def field_full_steps(self) -> float:
        """The drive's effective command (full steps): the filtered command
        ``c_f`` an interpolating drive sets its current from, else ``n / m``."""
        return self.state.cmd_f if self.p.interpolate else self.command_full_steps()

    def field_lag_full_steps(self) -> float:
        """The rotor's lag behind the field it follows: what loses synchronism."""
        return self.field_full_steps() - self.position_full_steps()

    # -- energy ------------------------------------------------------------------
    def stored_energy_j(self) -> float:
        """Magnetic + kinetic + detent energy (the detent's potential is
        ``-Td cos(4 Nr theta) / (4 Nr)``)."""
        p, s = self.p, self.state
        nr = p.rotor_teeth
        return (
            0.5 * p.inductance_h * (s.i_a * s.i_a + s.i_b * s.i_b)
            + 0.5 * p.inertia_kg_m2 * s.omega * s.omega
            - p.detent_n_m * math.cos(4.0 * nr * s.theta) / (4.0 * nr)
        )

    def torque_n_m(self) -> float:
        """The electromagnetic torque now (detent included)."""
        p, s = self.p, self.state
        x = p.rotor_teeth * s.theta
        sn, cs = math.sin(x), math.cos(x)
        return p.km_n_m_per_a * (s.i_b * cs - s.i_a * sn) - p.detent_n_m * 4.0 * sn * cs * (
            cs * cs - sn * sn
        )

    # -- driving -----------------------------------------------------------------
    def advance(self, t1: float, events=()) -> None:
        """Integrate to ``t1`` applying the step events on the way."""
        s = self.state
        at = self.at_steps
        for t_ev, step in events:
            if t_ev > s.t:
                self._integrate_to(t_ev)
            if at is not None:
                at.append(self.p.full_steps_at(s.theta))
            s.n += step
            if self.p.chopper == "hysteresis":
                self._recheck_bridges()
            elif self._stepped:
                self._fine_until = t_ev + FINE_WINDOW_TAUS * self.p.current_tau_s
        if t1 > s.t:
            self._integrate_to(t1)

    def _integrate_to(self, t_end: float) -> None:
        s, p = self.state, self.p
        exponential = p.long_step_s > 0 and p.chopper != "hysteresis"
        if exponential and s.t < self._fine_until:
            # a stepped reference's current transient: the fixed steps
            t_fine = min(t_end, self._fine_until)
            span = t_fine - s.t
            n = max(1, math.ceil(span / p.time_step_s - 1e-9))
            self._averaged(span / n, n)
            s.t = t_fine
            if t_end <= t_fine:
                return
        span = t_end - s.t
        # a trace samples every step: at the fixed step, so that its figures
        # (peaks, RMS, settle times over the samples) keep their resolution
        long = exponential and self.trace is None
        n = max(1, math.ceil(span / (p.long_step_s if long else p.time_step_s) - 1e-9))
        h = span / n
        if exponential:
            self._exponential(h, n, self.trace is None and not self.track_energy)
        elif p.chopper != "hysteresis":
            self._averaged(h, n)
        else:
            self._hysteresis(t_end, h)
        s.t = t_end

    def _recheck_bridges(self) -> None:
        """After a reference change, a hysteresis bridge whose current is
        outside the new band switches at once."""
        s, half = self.state, 0.5 * self.p.band_a
        ra, rb = self.refs[s.n % self.cycle]
        if s.i_a < ra - half:
            s.sw_a = 1
        elif s.i_a > ra + half:
            s.sw_a = -1
        if s.i_b < rb - half:
            s.sw_b = 1
        elif s.i_b > rb + half:
            s.sw_b = -1

    def _record(self, t: float) -> None:
        tr, s, p = self.trace, self.state, self.p
        assert tr is not None  # called only with a trace
        tr.t.append(t)
        tr.pos.append(p.full_steps_at(s.theta))
        tr.cmd.append(s.n / p.microstepping)
        tr.field_cmd.append(self.field_full_steps())
        tr.omega.append(s.omega)
        tr.i_a.append(s.i_a)
        tr.i_b.append(s.i_b)
        tr.torque.append(self.torque_n_m())

    def _rhs_constants(self):
        p = self.p
        return (
            p.rotor_teeth,
            p.km_n_m_per_a,
            p.detent_n_m,
            p.resistance_ohm,
            1.0 / p.inductance_h,
            1.0 / p.inertia_kg_m2,
            p.viscous_n_m_s,
            p.coulomb_n_m / FRICTION_WIDTH_RAD_S,
            p.coulomb_n_m,
            p.gravity_n_m * 0.5 * (1.0 / p.efficiency + p.efficiency),
            p.gravity_n_m * 0.5 * (1.0 / p.efficiency - p.efficiency) / FRICTION_WIDTH_RAD_S,
            p.gravity_n_m * 0.5 * (1.0 / p.efficiency - p.efficiency),
            p.oscillation_damping_n_m_s,
            1.0 / p.command_filter_s,
            _HALF / p.rotor_teeth / p.command_filter_s,
        )

    def _bridge(self):
        """The averaged bridge's right-hand side, one for both integrators
        (:meth:`_averaged`, :meth:`_exponential`), as ``(hold, f, lt)``:
        ``hold(cf)``, the bridge's hold voltages (R + lt) i_ref; ``f(th, w, ia,
        ib, cf, ha, hb)``, the derivatives of the rotor angle, its speed and the
        phase currents, the supply's power as the bridge gives it (``v i``: the
        fixed step's energy), the filtered command's derivative, the bridge
        voltages (the clamp's state) and the supply's power as the windings
        take it (``R i^2 + e i``: the exponential integrator's); ``lt``, the
        bridge's feedback gain.  The current chopper feeds the back-EMF
        forward; the L/R voltage drive (``lr``) is the supply ``+-V = (R +
        R_s) i_ref`` through the series resistance, so the winding sees ``(R +
        R_s) i_ref - R_s i`` and the back-EMF stays in the loop."""
        s, p = self.state, self.p
        (nr, km, td, r, inv_l, inv_j, b, cslope, tc, gmid, gslope, ghalf, dmp, inv_tf, kf) = (
            self._rhs_constants()
        )
        ra, rb = self.refs[s.n % self.cycle]
        vmax = p.supply_v
        feed = p.chopper != "lr"  # a current chopper feeds the back-EMF forward
        lt = p.inductance_h / p.current_tau_s if feed else p.series_ohm
        hold_a, hold_b = r * ra + lt * ra, r * rb + lt * rb
        interp, ipk = p.interpolate, p.peak_current_a
        t_load = self.load_torque_n_m
        wf = FRICTION_WIDTH_RAD_S
        cmd = s.n / p.microstepping

        def hold(cf):
            """The bridge's hold voltages (R + lt) i_ref: of the filtered
            command on an interpolating drive (the same at both midpoint
            stages and carried from a step's end to the next one's start)."""
            if not interp:
                return hold_a, hold_b
            a = _QUARTER + cf * _HALF
            qa = ipk * math.cos(a)
            qb = ipk * math.sin(a)
            return r * qa + lt * qa, r * qb + lt * qb

        def f(th, w, ia, ib, cf, ha, hb):
            x = nr * th
            sn = math.sin(x)
            cs = math.cos(x)
            ea = -km * w * sn
            eb = km * w * cs
            if feed:
                va = ha + ea - lt * ia
                vb = hb + eb - lt * ib
                if va > vmax:
                    va = vmax
                elif va < -vmax:
                    va = -vmax
                if vb > vmax:
                    vb = vmax
                elif vb < -vmax:
                    vb = -vmax
            else:  # the supply through the series resistor: no bridge limit
                va = ha - lt * ia
                vb = hb - lt * ib
            te = km * (ib * cs - ia * sn) - td * 4.0 * sn * cs * (cs * cs - sn * sn)
            if w > wf:
                load = tc + gmid + ghalf
            elif w < -wf:
                load = -tc + gmid - ghalf
            else:
                load = (cslope + gslope) * w + gmid
            lead = cmd - cf
            dw = (te - b * w - dmp * (w - kf * lead) - load - t_load) * inv_j
            return (
                w,
                dw,
                (va - r * ia - ea) * inv_l,
                (vb - r * ib - eb) * inv_l,
                va * ia + vb * ib,
                lead * inv_tf,
                va,
                vb,
                r * (ia * ia + ib * ib) + (ea * ia + eb * ib),
            )

        return hold, f, lt

    def _averaged(self, h: float, n: int) -> None:
        """``n`` RK4 steps of length ``h`` with the averaged bridge (the
        current-fed chopper or the L/R voltage drive, :meth:`_bridge`)."""
        s, p = self.state, self.p
        hold, f, _ = self._bridge()
        nr, interp = p.rotor_teeth, p.interpolate
        energy = self.track_energy
        cmd = s.n / p.microstepping

        th, w, ia, ib, e_in, cf = s.theta, s.omega, s.i_a, s.i_b, s.energy_in_j, s.cmd_f
        h2, h6 = 0.5 * h, h / 6.0
        rec, every = self.trace is not None, self.record_every or 0  # a trace has its period
        st = self.stats
        t = s.t
        for _ in range(n):
            d1 = f(th, w, ia, ib, cf, *hold(cf))
            c2 = cf + h2 * d1[5]
            d2 = f(th + h2 * d1[0], w + h2 * d1[1], ia + h2 * d1[2], ib + h2 * d1[3], c2, *hold(c2))
            c3 = cf + h2 * d2[5]
            d3 = f(th + h2 * d2[0], w + h2 * d2[1], ia + h2 * d2[2], ib + h2 * d2[3], c3, *hold(c3))
            c4 = cf + h * d3[5]
            d4 = f(th + h * d3[0], w + h * d3[1], ia + h * d3[2], ib + h * d3[3], c4, *hold(c4))
            th += h6 * (d1[0] + 2.0 * (d2[0] + d3[0]) + d4[0])
            w += h6 * (d1[1] + 2.0 * (d2[1] + d3[1]) + d4[1])
            ia += h6 * (d1[2] + 2.0 * (d2[2] + d3[2]) + d4[2])
            ib += h6 * (d1[3] + 2.0 * (d2[3] + d3[3]) + d4[3])
            cf += h6 * (d1[5] + 2.0 * (d2[5] + d3[5]) + d4[5])
            if energy:
                e_in += h6 * (d1[4] + 2.0 * (d2[4] + d3[4]) + d4[4])
            t += h
            if st is not None:
                st.note((nr * th - _QUARTER) / _HALF, cf if interp else cmd)
            if rec:
                self._since_record += 1
                if self._since_record >= every:
                    self._since_record = 0
                    s.theta, s.omega, s.i_a, s.i_b, s.cmd_f = th, w, ia, ib, cf
                    self._record(t)
        s.theta, s.omega, s.i_a, s.i_b, s.energy_in_j, s.cmd_f = th, w, ia, ib, e_in, cf
        if st is not None:
            st.steps += n
        self.substeps += n

    def _exponential(self, h: float, n: int, may_rest: bool) -> None:
        """``n`` steps of length ``h`` of the exponential integrator with the
        averaged bridge (or the L/R drive): the command filter exactly, each
        phase's current by ETDRK4 about its linear decay while its bridge is
        inside the supply's limits, the rest by RK4 (module docstring,
        "Integrator").  With ``may_rest`` (no trace, no energy), an axis at
        rest (:data:`REST_OMEGA_RAD_S` and the others) is left as it is."""
        s, p = self.state, self.p
        hold, f, lt = self._bridge()
        nr, r, inv_l = p.rotor_teeth, p.resistance_ohm, 1.0 / p.inductance_h
        inv_tf = 1.0 / p.command_filter_s
        vmax = p.supply_v
        feed = p.chopper != "lr"  # a current chopper's bridge clamps at the supply
        interp = p.interpolate
        energy = self.track_energy
        cmd = s.n / p.microstepping
        a_free = (r + lt) * inv_l
        free = etd_coefficients(a_free, h)
        plain = (1.0, 1.0, 0.5 * h, h / 6.0, h / 3.0, h / 6.0)
        e_half = math.exp(-0.5 * h * inv_tf)
        e_full = math.exp(-h * inv_tf)
        half_l = 0.5 * p.inductance_h

        th, w, ia, ib, e_in, cf = s.theta, s.omega, s.i_a, s.i_b, s.energy_in_j, s.cmd_f
        h2, h6 = 0.5 * h, h / 6.0
        rec, every = self.trace is not None, self.record_every or 0  # a trace has its period
        st = self.stats
        t = s.t
        ha0, hb0 = hold(cf)
        done = n
        for j in range(n):
            if (
                may_rest
                and j % REST_CHECK_STEPS == 0
                and abs(w) <= REST_OMEGA_RAD_S
                and abs(cmd - cf) <= REST_FILTER_FULL_STEPS
            ):
                d0 = f(th, w, ia, ib, cf, ha0, hb0)
                if (
                    abs(d0[1]) <= REST_ALPHA_RAD_S2
                    and abs(d0[2]) <= REST_DI_A_S
                    and abs(d0[3]) <= REST_DI_A_S
                ):
                    done = j
                    break
            cf_half = cmd + (cf - cmd) * e_half
            cf_end = cmd + (cf - cmd) * e_full
            ha1, hb1 = hold(cf_half)
            ha2, hb2 = hold(cf_end)
            d1 = f(th, w, ia, ib, cf, ha0, hb0)
            # a phase whose bridge is at the supply's limit has no fast decay to take exactly
            if free is not None and not (feed and (d1[6] == vmax or d1[6] == -vmax)):
                ka, (pa, pa2, qa, fa1, fa2, fa3) = a_free, free
            else:
                ka, (pa, pa2, qa, fa1, fa2, fa3) = 0.0, plain
            if free is not None and not (feed and (d1[7] == vmax or d1[7] == -vmax)):
                kb, (pb, pb2, qb, fb1, fb2, fb3) = a_free, free
            else:
                kb, (pb, pb2, qb, fb1, fb2, fb3) = 0.0, plain
            na1, nb1 = d1[2] + ka * ia, d1[3] + kb * ib
            ia2, ib2 = pa * ia + qa * na1, pb * ib + qb * nb1
            d2 = f(th + h2 * d1[0], w + h2 * d1[1], ia2, ib2, cf_half, ha1, hb1)
            na2, nb2 = d2[2] + ka * ia2, d2[3] + kb * ib2
            ia3, ib3 = pa * ia + qa * na2, pb * ib + qb * nb2
            d3 = f(th + h2 * d2[0], w + h2 * d2[1], ia3, ib3, cf_half, ha1, hb1)
            na3, nb3 = d3[2] + ka * ia3, d3[3] + kb * ib3
            ia4 = pa * ia2 + qa * (2.0 * na3 - na1)
            ib4 = pb * ib2 + qb * (2.0 * nb3 - nb1)
            d4 = f(th + h * d3[0], w + h * d3[1], ia4, ib4, cf_end, ha2, hb2)
            na4, nb4 = d4[2] + ka * ia4, d4[3] + kb * ib4
            th += h6 * (d1[0] + 2.0 * (d2[0] + d3[0]) + d4[0])
            w += h6 * (d1[1] + 2.0 * (d2[1] + d3[1]) + d4[1])
            ia1 = pa2 * ia + fa1 * na1 + fa2 * (na2 + na3) + fa3 * na4
            ib1 = pb2 * ib + fb1 * nb1 + fb2 * (nb2 + nb3) + fb3 * nb4
            if energy:  # the supply's work as the windings take it (module docstring)
                e_in += half_l * ((ia1 * ia1 + ib1 * ib1) - (ia * ia + ib * ib)) + h6 * (
                    d1[8] + 2.0 * (d2[8] + d3[8]) + d4[8]
                )
            ia, ib = ia1, ib1
            cf = cf_end
            ha0, hb0 = ha2, hb2
            t += h
            if st is not None:
                st.note((nr * th - _QUARTER) / _HALF, cf if interp else cmd)
            if rec:
                self._since_record += 1
                if self._since_record >= every:
                    self._since_record = 0
                    s.theta, s.omega, s.i_a, s.i_b, s.cmd_f = th, w, ia, ib, cf
                    self._record(t)
        s.theta, s.omega, s.i_a, s.i_b, s.energy_in_j, s.cmd_f = th, w, ia, ib, e_in, cf
        if st is not None:
            st.steps += done
        self.substeps += done

    def _hysteresis(self, t_end: float, h_max: float) -> None:
        """RK4 with the switching bridges, each switch on a step boundary."""
        s, p = self.state, self.p
        (nr, km, td, r, inv_l, inv_j, b, cslope, tc, gmid, gslope, ghalf, dmp, inv_tf, kf) = (
            self._rhs_constants()
        )
        ra, rb = self.refs[s.n % self.cycle]
        half = 0.5 * p.band_a
        vmax = p.supply_v
        t_load = self.load_torque_n_m
        wf = FRICTION_WIDTH_RAD_S
        rec, every = self.trace is not None, self.record_every or 0  # a trace has its period
        cmd = s.n / p.microstepping

        def f(th, w, ia, ib, cf, va, vb):
            x = nr * th
            sn = math.sin(x)
            cs = math.cos(x)
            ea = -km * w * sn
            eb = km * w * cs
            te = km * (ib * cs - ia * sn) - td * 4.0 * sn * cs * (cs * cs - sn * sn)
            if w > wf:
                load = tc + gmid + ghalf
            elif w < -wf:
                load = -tc + gmid - ghalf
            else:
                load = (cslope + gslope) * w + gmid
            lead = cmd - cf
            dw = (te - b * w - dmp * (w - kf * lead) - load - t_load) * inv_j
            return (
                w,
                dw,
                (va - r * ia - ea) * inv_l,
                (vb - r * ib - eb) * inv_l,
                va * ia + vb * ib,
                lead * inv_tf,
            )

        def rk4(y, h, va, vb):
            th, w, ia, ib, e, cf = y
            h2 = 0.5 * h
            d1 = f(th, w, ia, ib, cf, va, vb)
            d2 = f(
                th + h2 * d1[0],
                w + h2 * d1[1],
                ia + h2 * d1[2],
                ib + h2 * d1[3],
                cf + h2 * d1[5],
                va,
                vb,
            )
            d3 = f(
                th + h2 * d2[0],
                w + h2 * d2[1],
                ia + h2 * d2[2],
                ib + h2 * d2[3],
                cf + h2 * d2[5],
                va,
                vb,
            )
            d4 = f(
                th + h * d3[0],
                w + h * d3[1],
                ia + h * d3[2],
                ib + h * d3[3],
                cf + h * d3[5],
                va,
                vb,
            )
            h6 = h / 6.0
            return (
                th + h6 * (d1[0] + 2.0 * (d2[0] + d3[0]) + d4[0]),
                w + h6 * (d1[1] + 2.0 * (d2[1] + d3[1]) + d4[1]),
                ia + h6 * (d1[2] + 2.0 * (d2[2] + d3[2]) + d4[2]),
                ib + h6 * (d1[3] + 2.0 * (d2[3] + d3[3]) + d4[3]),
                e + h6 * (d1[4] + 2.0 * (d2[4] + d3[4]) + d4[4]),
                cf + h6 * (d1[5] + 2.0 * (d2[5] + d3[5]) + d4[5]),
            )

        def crossing(y0, y1, sw, ref, k):
            """Fraction of the step at which phase ``k``'s current left its band
            in the direction its bridge drives it (None if it did not)."""
            edge = ref + half if sw > 0 else ref - half
            g0, g1 = (y0[k] - edge) * sw, (y1[k] - edge) * sw
            if g1 <= 0.0 or g0 >= 0.0:
                return None
            return g0 / (g0 - g1)

        y = (s.theta, s.omega, s.i_a, s.i_b, s.energy_in_j, s.cmd_f)
        st = self.stats
        t = s.t
        n_steps = 0
        while t_end - t > 1e-15:
            h = min(h_max, t_end - t)
            # a current already past the edge its bridge drives it towards (a
            # located switch lands on the edge to within rounding) switches now
            if (y[2] - ra - half * s.sw_a) * s.sw_a >= 0.0:
                s.sw_a = -s.sw_a
            if (y[3] - rb - half * s.sw_b) * s.sw_b >= 0.0:
                s.sw_b = -s.sw_b
            sa, sb = s.sw_a, s.sw_b
            y1 = rk4(y, h, sa * vmax, sb * vmax)
            fa = crossing(y, y1, sa, ra, 2)
            fb = crossing(y, y1, sb, rb, 3)
            if fa is not None or fb is not None:
                frac = min(x for x in (fa, fb) if x is not None)
                h = h * frac
                y1 = rk4(y, h, sa * vmax, sb * vmax)
                if fa is not None and fa <= frac * (1.0 + 1e-12):
                    s.sw_a = -sa
                if fb is not None and fb <= frac * (1.0 + 1e-12):
                    s.sw_b = -sb
            y = y1
            t += h
            n_steps += 1
            if st is not None:
                st.note((nr * y[0] - _QUARTER) / _HALF, cmd)
            if rec:
                self._since_record += 1
                if self._since_record >= every:
                    self._since_record = 0
                    s.theta, s.omega, s.i_a, s.i_b, s.energy_in_j, s.cmd_f = y
                    self._record(t)
        s.theta, s.omega, s.i_a, s.i_b, s.energy_in_j, s.cmd_f = y
        if st is not None:
            st.steps += n_steps
        self.substeps += n_steps


#: The exponential integrator at the shipped long step (100 us) keeps every
#: step event's rotor position, the peak and the settled field lag within
#: this many full steps (0.5 um of carriage at 0.05 mm a full step) of the
#: fixed-step RK4 reference at 10 us, on the shipped moves
#: (tests/plant/test_stepper_integrator.py, which also checks that it falls
#: as the long step shrinks).
LONG_STEP_ERROR_FULL_STEPS = 0.01

#: After a step of a stepping current chopper's reference the exponential
#: integrator takes the fixed step for this many current-loop time constants:
#: the bridge slews at the supply's limit (about 70 us for a microstep of 3 A
#: through 4 mH at 48 V) and the current settles within tau, and a clamp that
#: lets go within a long step costs it most of its accuracy.
FINE_WINDOW_TAUS = 5.0

#: An axis at rest: speed, acceleration, the phase currents' rates and the
#: filter's distance to the command below these, looked at every
#: REST_CHECK_STEPS steps.  The rotor then creeps on by at most about w
#: times the friction band's time constant (a few ms): some 1e-6 rad, under
#: 1e-4 full steps (tests/plant/test_stepper_integrator.py), and the
#: exponential integrator leaves it there instead of stepping through the
#: wait (a ring-down of zeta 0.33 gets there some 50 ms after the stop; an
#: undamped rotor never does).
REST_CHECK_STEPS = 10
REST_OMEGA_RAD_S = 1e-4
REST_ALPHA_RAD_S2 = 0.1
REST_DI_A_S = 1e-3
REST_FILTER_FULL_STEPS = 1e-9

#: Below this |z| = a h the ETDRK4 coefficients lose digits to cancellation
#: (about 1e-16 x 4 / |z|^3 of them); there the plain RK4 step, whose error
#: on the decay is about |z|^5 / 120, takes the component instead.
ETD_MIN_Z = 0.05


def etd_coefficients(a: float, h: float) -> tuple[float, float, float, float, float, float] | None:
    """ETDRK4's (Cox and Matthews 2002, J. Comput. Phys. 176, 430) scalar
    coefficients for a component ``y' = -a y + N`` at step ``h``:
    ``(E, E^2, Q, f1, f2, f3)``, ``E = e^(z/2)``, ``E^2 = e^z``, ``Q = (E -
    1) / (-a)`` with ``z = -a h``; the
    step is ``A = E y + Q N(y)``, ``B = E y + Q N(A)``, ``C = E A + Q (2 N(B) -
    N(y))``, ``y1 = E^2 y + f1 N(y) + f2 (N(A) + N(B)) + f3 N(C)``, exact when
    ``N`` is constant.  None below :data:`ETD_MIN_Z`."""
    z = -a * h
    if -z < ETD_MIN_Z:
        return None
    e = math.exp(0.5 * z)
    e2 = math.exp(z)
    z3 = z * z * z
    return (
        e,
        e2,
        h * (e - 1.0) / z,
        h * (-4.0 - z + e2 * (4.0 - 3.0 * z + z * z)) / z3,
        h * 2.0 * (2.0 + z + e2 * (-2.0 + z)) / z3,
        h * (-4.0 - 3.0 * z - z * z + e2 * (4.0 - z)) / z3,
    )


def events_at_rate(
    t_start: float, freq_hz: float, count: int, step: int = 1
) -> list[tuple[float, int]]:
    """``count`` step events at ``freq_hz``, the first one period after
    ``t_start`` (as the pulse output starts a train)."""
    period = 1.0 / freq_hz
    return [(t_start + (k + 1) * period, step) for k in range(count)]


class BurstEvents:
    """The step events of a growing burst log, interval by interval, without
    rescanning it: a cursor on the first burst not yet handed out in full
    (the pulse output extends its last burst in place while a train runs).
    :meth:`between` must be called for consecutive intervals."""

    def __init__(self, bursts: list) -> None:
        self.bursts = bursts
        self._i = 0  # burst under the cursor
        self._k = 0  # its pulses already handed out

    def between(self, t0: float, t1: float) -> list[tuple[float, int]]:
        """The events of ``(t0, t1]``, in time order."""
        out: list[tuple[float, int]] = []
        bursts = self.bursts
        while self._i < len(bursts):
            t_first, period, n, step = bursts[self._i]
            while self._k < n:
                t = t_first + self._k * period
                if t > t1 + 1e-12:
                    return out
                if step != 0 and t > t0:
                    out.append((t, step))
                self._k += 1
            if self._i == len(bursts) - 1:
                return out  # the open burst may still grow
            self._i += 1
            self._k = 0
        return out


def events_from_bursts(bursts, t0: float, t1: float) -> list[tuple[float, int]]:
    """The step events of ``(t0, t1]`` from a pulse output's burst log
    (:class:`runner.plant.pto.PulseTrainLog`: ``[t_first, period, n, step]``,
    ``step`` 0 for a pulse the motor lost, which is no event)."""
    out = []
    for t_first, period, n, step in bursts:
        if step == 0 or t_first > t1 + 1e-12:
            continue
        last = t_first + (n - 1) * period
        if last <= t0:
            continue
        k0 = max(0, math.ceil((t0 - t_first) / period - 1e-9))
        for k in range(k0, n):
            t = t_first + k * period
            if t > t1 + 1e-12:
                break
            if t > t0:
                out.append((t, step))
    out.sort(key=lambda e: e[0])
    return out
