"""The report of a simulated run: the text ``pickarm simulate`` prints and its
``--json`` object, from a :class:`runner.sim.run.SimResult`.

Per move and in total, how the run compares with the plan; on the dynamic
plant also what the motors did (:mod:`runner.sim.motor_run`): the JSON adds
its keys (``plant``, the motors' per axis of each move and in ``totals``, the
rotors' Table 8 deviations), the kinematic plant's output is unchanged; a CAN
run and a networked plant add their lines and keys.  :func:`faulted` is the
run's verdict for the exit status.  ``pickarm simulate`` and ``pickarm
commission`` print these.
"""

from __future__ import annotations

import os
import time

#: When this module was imported: the fallback start of the process.
_IMPORTED = time.monotonic()


def process_elapsed_s() -> float:
    """Seconds since this process started (interpreter start-up included, at
    the kernel's clock-tick resolution), or since pickarm was imported where
    /proc cannot tell."""
    try:
        with open("/proc/self/stat", encoding="ascii") as fh:
            start_ticks = int(fh.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime", encoding="ascii") as fh:
            uptime = float(fh.read().split()[0])
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return time.monotonic() - _IMPORTED


MM = 1000.0


def faulted(result) -> bool:
    return (
        result.faulted or bool(result.injected) or bool(result.can and result.can.get("bus_faults"))
    )


def unfired(result) -> list[str]:
    """Injected faults the run ended before: said, so that a clean run is not
    mistaken for a fault the PLC survived."""
    return [
        f"fault {f.name}{':' + f.axis if hasattr(f, 'axis') else ''} at {f.at_s:g} s was not "
        f"injected: the run ended at {result.record.sim_time_s:.3f} s"
        for f in result.gantry.unfired_faults
    ]


def fault_names(result) -> list[str]:
    """Every fault of the run by name: injected ones, the PLC's, an unfinished run."""
    # start-up: the simulation loads after the command line is read (--help, a usage error)
    from runner.sim.run import error_names, fault_label

    out = [
        f"injected {name} at {t:.3f} s"
        for name, t in sorted(result.injected.items(), key=lambda i: i[1])
    ]
    if result.can is not None:
        out += [
            f"bus fault {label} at {t:.3f} s"
            for label, t in result.can.get("bus_faults", {}).items()
        ]
    if result.plc_faults:  # the PLC's error names are read from its sources only when needed
        names = error_names()
        out += [
            f"PLC fault {fault_label(code, names)} at {t:.3f} s" for t, code in result.plc_faults
        ]
    if result.motor is not None:
        out += [
            f"move {m.index + 1} ({m.name}, row {m.row}) lost {abs(a.steps_lost)} full steps on "
            f"{axis.upper()}"
            for m, mv in zip(result.moves, result.motor.moves)
            for axis, a in (("x", mv.x), ("y", mv.y))
            if a is not None and a.lost
        ]
    if result.record.stop_reason == "time cap":
        out.append(f"run did not finish within {result.record.sim_time_s:.3f} s simulated")
    return out


def result_json(result) -> dict:
    """The run as one JSON object (the same numbers the text shows)."""
    # start-up: the simulation loads after the command line is read (--help, a usage error)
    from runner.sim.metrics import BLENDED_KEYS, to_jsonable

    def plain(obj) -> dict:
        # a blended run's own keys only where they hold a value: the other
        # methods' output stays as it was
        d = to_jsonable(obj)
        for key in BLENDED_KEYS:
            if key in d and d[key] is None:
                del d[key]
        return d

    moves = []
    for m in result.moves:
        d = plain(m)
        d["duration_error_s"] = m.duration_error_s
        moves.append(d)
    out = {
        "backend": result.backend,
        **({"program": result.program} if result.program is not None else {}),
        "rows": result.rows,
        "scan_time_s": result.scan_time_s,
        "simulated_s": result.record.sim_time_s,
        "scans": result.record.scans,
        "wall_s": result.record.wall_s,
        "real_time_factor": to_jsonable(result.real_time_factor),
        # the whole process so far: start-up, planning, ST, build and the loop
        "process_wall_s": (process := process_elapsed_s()),
        "process_real_time_factor": result.record.sim_time_s / process if process > 0 else None,
        "stop_reason": result.record.stop_reason,
        "loop": result.record.loop,
        "moves": moves,
        "totals": plain(result.totals),
        "faults": fault_names(result),
        "unfired_faults": unfired(result),
        "trace": str(result.trace) if result.trace else None,
        **({"can": _can_json(result.can)} if result.can is not None else {}),
        **({"io": result.io} if result.io is not None else {}),
    }
    if result.motor is not None:
        _motor_json(out, result)
    return out


def _motor_json(out: dict, result) -> None:
    """The dynamic plant's keys, added to the kinematic ones (which keep
    their place and meaning): ``plant``, every move's motors per axis (null
    for an axis without pulses), the totals per axis, and the rotors' Table 8
    deviations."""
    # start-up: the simulation loads after the command line is read (--help, a usage error)
    from runner.sim.metrics import to_jsonable

    motor = result.motor
    out["plant"] = "dynamic"
    for d, mv in zip(out["moves"], motor.moves):
        for axis in ("x", "y"):
            got = getattr(mv, axis)
            d[axis].update(to_jsonable(got) if got is not None else dict.fromkeys(_MOTOR_KEYS))
    out["totals"].update(to_jsonable(motor.totals))
    out["totals"]["table8_rotor"] = to_jsonable(motor.table8)


#: The per-axis keys the dynamic plant adds to a move (codegen.motor.motor_metrics.SampledMove).
_MOTOR_KEYS = (
    "peak_lag_full_steps",
    "steps_lost",
    "settled_error_full_steps",
    "overshoot_full_steps",
    "start_settle_s",
    "min_torque_margin_n_m",
)


def _can_json(can: dict) -> dict:
    return {**can, "trace": str(can["trace"]) if can.get("trace") else None}


def _process_rtf(sim_time_s: float) -> str:
    elapsed = process_elapsed_s()
    return f"{elapsed:.2f} s, {sim_time_s / elapsed:.1f}x" if elapsed > 0 else "-"


def _per_axis(d: dict | None) -> str:
    return f"X {d['x']} Y {d['y']}" if d else "-"


def _mm(v: float | None, width: int = 7) -> str:
    return f"{v * MM:{width}.3f}" if v is not None else " " * (width - 1) + "-"


def _rows_text(result) -> str:
    """The rows of the run: the operator's, or what a host on the bus asked
    for with its last command (the PLC runs those, whatever --rows said)."""
    c = result.can
    if c is not None and c.get("host") in ("bus", "replay") and "host_rows" in c:
        asked = c["host_rows"]
        return f"rows {asked if asked else 'a full tray'} (asked by the {c['host']} host)"
    return f"rows {result.rows}"


def _program_text(result) -> str:
    """Which program of the engine ran: its native (C) or its Python program."""
    program = getattr(result, "program", None)
    return f"{program} program in the " if program else ""


def format_result(result) -> str:
    """The human-readable report of a run."""
    r, t = result.record, result.totals
    b = t.blended
    rtf = result.real_time_factor
    width = max([12] + [len(m.name) for m in result.moves])  # blended names are longer
    lines = [
        f"backend {result.backend}: {r.sim_time_s:.3f} s simulated in {r.scans} scans of "
        f"{result.scan_time_s * 1e3:g} ms; {_program_text(result)}{r.loop} scan loop {r.wall_s:.3f} s wall, "
        f"{rtf:.1f}x real time; whole process so far {_process_rtf(r.sim_time_s)}",
        f"{_rows_text(result)}, ended: {r.stop_reason}"
        + (
            " (but moves lost steps: a fault, see below)"
            if result.motor is not None and result.motor.lost_steps
            else ""
        )
        + ("; plant dynamic (a stepper model per axis)" if result.motor is not None else ""),
        "",
        "  #  move"
        + " " * (width - 2)
        + "row  duration  planned   diff ms  drift ms  gap/T  starts X/Y"
        "  plan X/Y  endpoint X/Y  path max mm  rms mm" + ("  clear mm" if b else ""),
    ]
    for m in result.moves:
        flag = "" if m.complete else "  (incomplete)"
        clear = f"  {_mm(m.corridor_m, 8)}" if b else ""
        lines.append(
            f"{m.index + 1:3d}  {m.name:<{width}s} {m.row:3d}  {m.duration_s:8.4f}  {m.planned_s:7.4f}"
            f"  {m.duration_error_s * 1e3:8.3f}  {max(m.x.max_drift_s, m.y.max_drift_s) * 1e3:8.3f}"
            f"  {max(m.x.max_gap_ratio, m.y.max_gap_ratio):5.2f}  {m.x.starts:5d}/{m.y.starts:<3d}"
            f"  {m.x.planned_starts:4d}/{m.y.planned_starts:<3d}"
            f"  {m.x.endpoint_error:6d}/{m.y.endpoint_error:<6d}  {_mm(m.path_max_m, 11)}"
            f"  {_mm(m.path_rms_m, 6)}{clear}{flag}"
        )
    lines += [
        "",
        f"moves {t.moves} ({t.complete_moves} complete); largest |duration - plan| "
        f"{t.max_duration_error_s * 1e3:.3f} ms; largest section-boundary drift {t.max_drift_s * 1e3:.3f} ms",
        f"start-stops per axis: X {t.starts['x']} Y {t.starts['y']} (tables predict X "
        f"{t.planned_starts['x']} Y {t.planned_starts['y']}; "
        f"{'the blended plan' if b else 'section 5.3'} predicts "
        f"{_per_axis(t.plan_motor_starts)} for {t.rows} rows); start events {t.start_events} "
        f"({'the blended plan' if b else 'section 5.3'}: {t.plan_start_events})",
        f"endpoint error at the end: X {t.endpoint_error['x']} Y {t.endpoint_error['y']} pulses "
        f"(largest X {t.max_endpoint_error['x']} Y {t.max_endpoint_error['y']}; against the "
        f"geometry's targets, largest X {t.max_target_error['x']} Y {t.max_target_error['y']})",
        f"path deviation from the planned {'path' if b else 'circle'}: max {_mm(t.path_max_m, 1)} mm, "
        f"RMS {_mm(t.path_rms_m, 1)} mm",
        f"largest gap at a section change: {t.max_gap_ratio:.3f} local pulse periods",
    ]
    if b:
        lines += _blended_lines(b, result.scan_time_s)
    if t.table8:
        points = ", ".join(f"X {x:.4f}: {dev * MM:+.3f}" for x, dev in t.table8)
        lines.append(f"Table 8 check points, Y deviation in mm along trajectory 1: {points}")
    if result.motor is not None:
        lines += _motor_lines(result)
    faults = fault_names(result)
    lines.append("faults: " + ("; ".join(faults) if faults else "none"))
    lines += [f"note: {text}" for text in unfired(result)]
    if result.trace:
        lines.append(f"trace: {result.trace}")
    if result.io is not None:
        lines.append(_io_line(result.io))
    if result.can is not None:
        c = result.can
        bus_faults = (
            ", ".join(f"{k} at {v:.3f} s" for k, v in c.get("bus_faults", {}).items()) or "none"
        )
        if "bus" in c:
            lines.append(
                f"CAN {c['bus']}, host {c['host']}: {c['frames_sent']} frames sent, "
                f"{c['frames_received']} received; bus faults: {bus_faults}"
            )
        if "drives" in c:
            d = c["drives"]
            emcy = (
                "; ".join(f"{a.upper()} {', '.join(e)}" for a, e in d["emcy"].items() if e)
                or "none"
            )
            lines.append(
                f"CiA 402 drives, SYNC every {d['sync_period_s'] * 1e3:g} ms: {d['frames']} frames "
                f"on the drive bus ({d['bus_load']:.0%} of {d['bitrate'] / 1e3:g} kbit/s); EMCY: {emcy}; "
                f"X {d['drive_states']['x']}, Y {d['drive_states']['y']}"
            )
        if c.get("replay_ignored"):
            what = ", ".join(f"{n} {why}" for why, n in c["replay_ignored"].items())
            lines.append(f"note: the replay did not send command frames of the recording: {what}")
        if c.get("trace"):
            lines.append(f"CAN trace: {c['trace']}")
    return "\n".join(lines) + "\n"


def _io_line(io: dict) -> str:
    """The network transport's exchanges, in one line."""
    lat = io["latency_ms"]
    if lat["p50"] is None:
        timing = "no reply"
    else:
        timing = (
            f"latency p50 {lat['p50']:.3f} ms, p95 {lat['p95']:.3f} ms, max {lat['max']:.3f} ms"
        )
    lost = (
        f"; link lost at {io['link_lost_at_s']:.3f} s: {io['link_lost']}" if io["link_lost"] else ""
    )
    return (
        f"I/O modbus://{io['address']}, {io['pace']} pace (poll {io['poll_s'] * 1e3:g} ms): "
        f"{io['round_trips']} round trips, {timing}, {io['retries']} retries{lost}; "
        f"measured on {io['measured_on']}"
    )


def _blended_lines(b, scan_time_s: float) -> list[str]:
    """What a blended run adds to the report (runner.sim.metrics.BlendedTotals)."""

    def per_trip(axis: str) -> str:
        low, high = b.trip_starts[axis]
        return f"{axis.upper()} {low}" if low == high else f"{axis.upper()} {low}-{high}"

    def rate(v: float | None) -> str:
        return f"{v:.1f}" if v is not None else "-"

    def secs(v: float | None) -> str:
        return f"{v:.3f} s" if v is not None else "-"

    step_mm = "" if b.corridor_m is None else " (whole steps)"
    lines = [
        f"motor starts per one-way trip ({b.trips} trips): {per_trip('x')}, {per_trip('y')}",
        f"corridor: least clearance {_mm(b.corridor_m, 1)} mm{step_mm}, {b.corridor_violations} "
        "trips below the tray mouth off the pick column or above the apex",
        f"tray: {b.tray_advances} advances beside the trips; the arm at least "
        f"{_mm(b.tray_clearance_m, 1)} mm above the tray mouth while the tray moved; "
        f"{b.waits} back moves waited for it (longest wait at the drop {b.longest_wait_s:.3f} s "
        f"beyond the release, scans included)",
        f"cycle of a row (grip to grip): {secs(b.cycle_s)} simulated, {secs(b.planned_cycle_s)} planned "
        f"(motor start times charged); rows per hour {rate(b.rows_per_hour)} simulated, "
        f"{rate(b.planned_rows_per_hour)} planned; the whole run {rate(b.run_rows_per_hour)}",
    ]
    return lines


def _opt(v: float | None, spec: str, width: int = 0) -> str:
    """``v`` formatted with ``spec``, or ``-``, right-aligned in ``width``."""
    return f"{v:{spec}}".rjust(width) if v is not None else "-".rjust(width)


def _motor_lines(result) -> list[str]:
    """The dynamic plant's motors: per move and axis, and in total."""
    motor, t = result.motor, result.motor.totals
    lines = [
        "",
        "motors (dynamic plant), full steps: peak lag, steps lost in the move (whole cycles), "
        "settled error after it, overshoot; start settle s; smallest torque margin N m",
        "  #  move          row  axis  peak lag   lost  settled  overshoot  settle s  margin N m",
    ]
    for m, mv in zip(result.moves, motor.moves):
        for axis in ("x", "y"):
            a = getattr(mv, axis)
            if a is None:
                continue
            lines.append(
                f"{m.index + 1:3d}  {m.name:<12s} {m.row:3d}  {axis.upper():>4s}  "
                f"{a.peak_lag_full_steps:8.2f}  {a.steps_lost:+5d}  {a.settled_error_full_steps:+7.2f}"
                f"  {a.overshoot_full_steps:9.2f}  {_opt(a.start_settle_s, '.3f', 8)}"
                f"  {_opt(a.min_torque_margin_n_m, '.3f', 10)}"
            )
    for axis in ("x", "y"):
        lines.append(
            f"motor {axis.upper()}: largest peak lag {t.peak_lag_full_steps[axis]:.2f}, steps lost "
            f"{t.steps_lost[axis]} in its moves (net {t.net_steps_lost[axis]:+d}), settled error at the end {_opt(t.settled_error_full_steps[axis], '+.2f')}, "
            f"largest overshoot {t.overshoot_full_steps[axis]:.2f} full steps; slowest start settle "
            f"{_opt(t.start_settle_s[axis], '.3f')} s (the paper: 0.02 s); smallest torque margin "
            f"{_opt(t.min_torque_margin_n_m[axis], '.3f')} N m"
        )
    if motor.table8:
        points = ", ".join(f"X {x:.4f}: {dev * MM:+.3f}" for x, dev in motor.table8)
        lines.append(
            f"Table 8 check points, the rotors' Y deviation in mm along trajectory 1: {points}"
        )
    return lines
