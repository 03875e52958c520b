"""The network plant's pulse module playing a section's ramp by itself, open
loop on the plant's clock, as a remote pulse-train module does (wall pace).

On a polled bus the PLC's per-scan ramp frequency is wrong twice over: it is
closed on a ``Count`` up to a poll old, and it is played for a whole poll
instead of one scan (docs/benchmarks.md, "Wall pace and the blended
default").  So the command record carries each section as planned (start
and end frequency, duration, pulses: PA_PTO_REGS's ramp members,
:data:`runner.signals.RAMP_REGISTERS`), and :class:`AxisRamp` turns them,
interval by interval, into the registers the plant's pulse output
(:class:`runner.plant.pto.PulseOutput`) plays:

* a ramp section (start and end frequency differ) at the mean frequency of
  its planned position law over the interval, the law of PA_RampPhase
  (plc/pa_axis_pto.st): ``n(t) = P u (2 Fs + (Fe - Fs) u) / (Fs + Fe)``,
  ``u = t / D``, which is the linear ramp from Fs to Fe scaled so that
  ``n(D) = P`` exactly.  The pulses of an interval are then the law's
  increase over it, and a section's are ``n(D) - n(0) = P``: the count is
  the integral of the frequency played;
* a section's clock starts at its start edge, at the switch into it (the
  pulse that ends the section before), or when a new ``Preset`` names it
  after a dwell;
* at a switch the module goes on into the queued section (its registers are
  the module's until the PLC's record names it), so a ramp never waits a poll
  for the PLC to see the switch;
* a constant section plays the record's frequency.

In lockstep none of this is used: the plant plays the PLC's frequency, so a
network run stays the in-process run scan by scan.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Section:
    """One section as the module plays it."""

    end: int  # Count at which it ends
    pulses: int
    from_hz: float
    to_hz: float
    dur_s: float
    forward: bool
    tau_s: float = 0.0  # time into it on the module's clock

    @property
    def is_ramp(self) -> bool:
        return (
            self.pulses > 0
            and self.from_hz != self.to_hz
            and self.dur_s > 0
            and self.from_hz + self.to_hz > 0
        )


def law_pulses(sec: Section, tau_s: float) -> float:
    """Planned pulses of a ramp section ``tau_s`` into it (module docstring)."""
    u = min(max(tau_s / sec.dur_s, 0.0), 1.0)
    fs, fe = sec.from_hz, sec.to_hz
    return sec.pulses * u * (2.0 * fs + (fe - fs) * u) / (fs + fe)


def law_hz(sec: Section, tau_s: float) -> float:
    """The law's frequency at ``tau_s``: the linear ramp, scaled to end on P."""
    u = min(max(tau_s / sec.dur_s, 0.0), 1.0)
    fs, fe = sec.from_hz, sec.to_hz
    return 2.0 * sec.pulses / (sec.dur_s * (fs + fe)) * (fs + (fe - fs) * u)


def interval_hz(sec: Section, dt_s: float) -> float:
    """The frequency of the coming interval: the law's mean over it (over its
    part before the section's planned end); past that end, the faster end's,
    so that pulses left by a late start or rounding are not held back."""
    tau0 = sec.tau_s
    tau1 = min(tau0 + dt_s, sec.dur_s)
    if tau1 <= tau0:
        return max(sec.from_hz, sec.to_hz)
    return (law_pulses(sec, tau1) - law_pulses(sec, tau0)) / (tau1 - tau0)


class AxisRamp:
    """One axis's pulse module (module docstring).  :meth:`registers` before
    the plant's interval, :meth:`after` with the Count and Running it left."""

    def __init__(self, axis: str) -> None:
        self.a = axis.upper()
        self.sec: Section | None = None
        self.own = False  # sec was switched into here; the PLC's record does not name it yet
        self.prev_end: int | None = None  # the end of the section switched out of
        self.seq: int | None = None
        self._queued: Section | None = None  # the queued section given this interval
        self._count0 = 0
        self._freq = 0.0
        self.switches = 0  # switches the module went on through by itself

    def registers(self, rec: dict, seq: int, count: int, dt_s: float) -> dict:
        """The pulse output's registers for the coming interval, from the latest
        record ``rec`` (its register and ramp values by name), the start number
        the plant took (``seq``) and the Count now."""
        a = self.a
        self._queued = None
        if not rec[f"{a}Enable"]:
            self.sec, self.own, self.seq = None, False, None
            return rec
        if seq != self.seq:  # a start: Count restarts at 0
            self.seq, self.sec, self.own, count = seq, None, False, 0
        self._count0 = count
        preset = int(rec[f"{a}Preset"])
        sec = self.sec
        if sec is not None and sec.end == preset:
            self.own = False  # the record names the section played
        elif not (sec is not None and self.own and preset == self.prev_end):
            sec = self.sec = self._record_section(rec, preset)
            self.own = False
        if sec is None:
            return rec
        out = dict(rec)
        if self.own:
            out[f"{a}Preset"] = sec.end
            out[f"{a}Dir"] = sec.forward
            out[f"{a}Freq"] = sec.from_hz
            out[f"{a}NextValid"] = False
            out[f"{a}NextCount"] = 0
            out[f"{a}NextFreq"] = 0.0
        elif rec[f"{a}NextValid"]:
            self._queued = Section(
                sec.end + int(rec[f"{a}NextCount"]),
                int(rec[f"{a}NextCount"]),
                float(rec[f"{a}NextFromHz"]),
                float(rec[f"{a}NextToHz"]),
                int(rec[f"{a}NextUs"]) * 1e-6,
                bool(rec[f"{a}NextDir"]),
            )
        if sec.is_ramp:
            out[f"{a}Freq"] = interval_hz(sec, dt_s)
        self._freq = float(out[f"{a}Freq"])
        return out

    def after(self, count: int, running: bool, dt_s: float) -> None:
        """The interval ran: the section's clock on, and a switch into the queued
        section taken as the module's own."""
        sec = self.sec
        if sec is None:
            return
        tau1 = sec.tau_s + dt_s
        sec.tau_s = tau1
        nxt = self._queued
        if nxt is None or not (count > sec.end or (count == sec.end and running)):
            return
        # when in the interval the switch came: a ramp at its planned end, a
        # constant section when its remaining pulses were played
        if sec.is_ramp:
            into = tau1 - sec.dur_s
        elif self._freq > 0:
            into = dt_s - (sec.end - self._count0) / self._freq
        else:
            into = 0.0
        nxt.tau_s = min(max(into, 0.0), dt_s)
        self.prev_end, self.sec, self.own = sec.end, nxt, True
        self.switches += 1

    def _record_section(self, rec: dict, preset: int) -> Section | None:
        a = self.a
        pulses = int(rec[f"{a}SectionPulses"])
        if pulses <= 0:
            return None  # a dwell, or a program that sends no ramps: the record as it is
        return Section(
            preset,
            pulses,
            float(rec[f"{a}FromHz"]),
            float(rec[f"{a}ToHz"]),
            int(rec[f"{a}SectionUs"]) * 1e-6,
            bool(rec[f"{a}Dir"]),
        )
