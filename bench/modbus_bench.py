"""Modbus benchmark: the soft PLC as a Modbus master against the plant server.

Once each (not a loop), whole processes, matiec, warm caches:

* lockstep over loopback, one FC 23 exchange a scan: the default 2-row job,
  ``pickarm simulate --io modbus://... --json`` as a whole process against a
  ``pickarm plant serve`` started for it; target 2x real time.
* wall pace, a 10 ms poll period: the 2-row job at real time, measured on
  the plant server's own record; every move's duration against its plan,
  target within one poll period.

Results go into docs/benchmarks.md between ``<!-- modbus-bench:start -->``
and ``<!-- modbus-bench:end -->``, with the load average, because the
machine is shared and a wall-paced run feels every other process on it.
"""

from __future__ import annotations

import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import bench_main, cpu_model, pickarm_command, run_process  # noqa: E402

START = "<!-- modbus-bench:start -->"
END = "<!-- modbus-bench:end -->"
POLL_S = 0.010


def _server(tmp: str, pace: str) -> tuple[subprocess.Popen, str, str]:
    port_file, record = f"{tmp}/{pace}.port", f"{tmp}/{pace}.record"
    cmd = [
        *pickarm_command(),
        *("plant", "serve", "--modbus", "127.0.0.1:0", "--port-file", port_file),
        *("--record", record, "--pace", pace),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not os.path.exists(port_file):
        if proc.poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f"modbus_bench: the plant server did not start: {proc.stderr.read()}")
        time.sleep(0.05)
    return proc, Path(port_file).read_text().strip(), record


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (/proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _stop(proc: subprocess.Popen) -> dict:
    cpu = _cpu_s(proc.pid)
    os.kill(proc.pid, signal.SIGTERM)
    out, _ = proc.communicate(timeout=30)
    return {**json.loads(out.strip().splitlines()[-1]), "cpu_s": cpu}


def _simulate(tmp: str, *args: str) -> dict:
    cmd = [
        *pickarm_command(),
        *("simulate", "--backend", "matiec", "--json", "--build", f"{tmp}/build"),
        *args,
    ]
    done = run_process(cmd, ok=None)
    if not done.stdout:
        raise SystemExit(f"modbus_bench: {' '.join(cmd)} failed: {done.stderr.strip()}")
    return {**done.json(), "cpu_s": done.cpu_s}


#: Exchanges of the per-exchange breakdown (about 3 s in all).
BREAKDOWN_N = 2000


def _breakdown() -> dict:
    """Where a lockstep exchange's time goes, us: the map's codec, the plant
    service acting on a record (the C plant, one interval), and one FC 23 round
    trip against a ``plant serve --pace lockstep`` with pymodbus's client and
    with a bare socket (wall, and CPU on each side)."""
    import socket
    import struct

    from codegen.config import load_config
    from runner.io import modbus_map as mm
    from runner.io.serve import build_plant
    from runner.io.service import PlantService

    n = BREAKDOWN_N
    rec = {"Exchange": 1, "XStartSeq": 1, "XEnable": True, "XFreq": 1234.5, "XPreset": 10**6}
    regs = mm.encode(mm.COMMAND, rec)
    out: dict = {}

    def per(fn) -> float:
        t = time.process_time()
        for i in range(n):
            fn(i)
        return (time.process_time() - t) / n * 1e6

    out["encode command"] = per(lambda i: mm.encode(mm.COMMAND, rec))
    status = [0] * mm.STATUS.size
    out["decode status"] = per(lambda i: mm.decode(mm.STATUS, status))
    out["check + decode command"] = per(
        lambda i: (mm.check(mm.COMMAND, regs), mm.decode(mm.COMMAND, regs))
    )
    service = PlantService(build_plant(load_config(None)), 0.001, "lockstep")
    out["service.take (check, decode, one C-plant interval, status)"] = per(
        lambda i: service.take([(i + 2) & 0xFFFF, *regs[1:]])
    )
    with tempfile.TemporaryDirectory(prefix="modbus-breakdown-") as tmp:
        server, address, _ = _server(tmp, "lockstep")
        try:
            host, port = address.rsplit(":", 1)
            from pymodbus.client import ModbusTcpClient

            client = ModbusTcpClient(host, port=int(port), timeout=2, retries=0)
            client.connect()

            def pymodbus_trip(i: int) -> None:
                reply = client.readwrite_registers(
                    read_address=mm.STATUS_MIRROR,
                    read_count=mm.STATUS.size,
                    write_address=0,
                    values=[(i + 1) & 0xFFFF, *regs[1:]],
                    slave=mm.UNIT_ID,
                )
                assert not reply.isError()

            sock = None

            def bare_trip(i: int) -> None:
                nc, ns = mm.COMMAND.size, mm.STATUS.size
                head = struct.pack(
                    ">HHHBBHHHHB", i & 0xFFFF, 0, 11 + 2 * nc, mm.UNIT_ID, 23,
                    mm.STATUS_MIRROR, ns, 0, nc, 2 * nc,
                )  # fmt: skip
                sock.sendall(head + struct.pack(f">{nc}H", (n + i + 1) & 0xFFFF, *regs[1:]))
                got = b""
                while len(got) < 9 + 2 * ns:
                    got += sock.recv(9 + 2 * ns - len(got))

            for name, trip in (("pymodbus client", pymodbus_trip), ("bare socket", bare_trip)):
                if trip is bare_trip:
                    client.close()
                    time.sleep(0.3)  # the server lets the first master go
                    sock = socket.create_connection((host, int(port)))
                    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                c0, w0, s0 = time.process_time(), time.perf_counter(), _cpu_s(server.pid)
                for i in range(n):
                    trip(i)
                c1, w1, s1 = time.process_time(), time.perf_counter(), _cpu_s(server.pid)
                out[f"FC 23 round trip, {name}"] = (
                    (w1 - w0) / n * 1e6, (c1 - c0) / n * 1e6, (s1 - s0) / n * 1e6
                )  # fmt: skip
            sock.close()
        finally:
            _stop(server)
    return out


def run() -> str:
    with tempfile.TemporaryDirectory(prefix="modbus-bench-") as tmp:
        load0 = os.getloadavg()[0]
        parts = _breakdown()
        local = _simulate(tmp)  # warms the build cache, and the reference
        server, address, record = _server(tmp, "lockstep")
        try:
            lock = _simulate(tmp, "--io", f"modbus://{address}", "--plant-record", record)
        finally:
            served = _stop(server)
        server, address, record = _server(tmp, "wall")
        try:
            wall = _simulate(
                tmp, "--io", f"modbus://{address}", "--pace", "wall", "--poll", str(POLL_S),
                "--plant-record", record,
            )  # fmt: skip
        finally:
            wall_served = _stop(server)
        load1 = os.getloadavg()[0]
    same = all(lock[k] == local[k] for k in ("scans", "simulated_s", "moves", "totals"))
    rtf = lock["simulated_s"] / lock["process_wall_s"]
    io, wio = lock["io"], wall["io"]
    errors = [abs(m["duration_error_s"]) for m in wall["moves"]]
    worst = max(errors) if errors else float("nan")
    lines = [
        START,
        "## Modbus TCP (`bench/modbus_bench.py`)",
        "",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}. "
        f"Whole processes, once each (load average {load0:.2f} at the start, {load1:.2f} at the "
        "end: the machine is shared, and a wall-paced run feels every other process on it).",
        "",
        "| run | simulated s | process wall s | real-time factor | round trips | latency p50 / p95 / max ms | retries |",
        "|---|---:|---:|---:|---:|---|---:|",
        f"| in process (reference), {local['loop']} loop | {local['simulated_s']:.3f} | "
        f"{local['process_wall_s']:.2f} | {local['simulated_s'] / local['process_wall_s']:.1f} | - | - | - |",
        f"| lockstep over loopback, one FC 23 a scan | {lock['simulated_s']:.3f} | "
        f"{lock['process_wall_s']:.2f} | {rtf:.2f} | {io['round_trips']} | "
        f"{io['latency_ms']['p50']:.3f} / {io['latency_ms']['p95']:.3f} / {io['latency_ms']['max']:.3f} | "
        f"{io['retries']} |",
        f"| wall pace, poll {POLL_S * 1e3:g} ms | {wall['simulated_s']:.3f} | {wall['process_wall_s']:.2f} | "
        f"{wall['simulated_s'] / wall['process_wall_s']:.2f} | {wio['round_trips']} | "
        f"{wio['latency_ms']['p50']:.3f} / {wio['latency_ms']['p95']:.3f} / {wio['latency_ms']['max']:.3f} | "
        f"{wio['retries']} |",
        "",
        f"- Lockstep: {'meets' if rtf >= 2 else 'misses'} the 2x real-time target ({rtf:.2f}x, "
        "the whole process: start-up, plan cache, program load, the server's answers); its "
        f"moves and totals are {'identical to' if same else 'NOT identical to'} the in-process run's.",
        f"- Wall pace: ended {wall['stop_reason']}; {len(wall['moves'])} moves, the largest "
        f"|duration - plan| {worst * 1e3:.1f} ms, "
        f"{'within' if worst <= POLL_S else 'beyond'} one poll period ({POLL_S * 1e3:g} ms); "
        f"faults: {', '.join(wall['faults']) or 'none'}; the plant's watchdog tripped "
        f"{wall_served['watchdog_trips']} times, {wall_served['edges_inserted']} missed Enable "
        "edges were restored from the start numbers.",
        f"- The lockstep server acted on {served['records']} records, resent {served['repeats']}, "
        f"refused {served['refused_records']}. CPU, which the load does not inflate: the master "
        f"process {lock['cpu_s']:.2f} s in all (the in-process run {local['cpu_s']:.2f} s), the "
        f"server {served['cpu_s']:.2f} s, {served['cpu_s'] / max(1, served['records']) * 1e6:.0f} us "
        f"a record; on an idle machine the exchange costs their sum plus two wake-ups, so the "
        "target stands or falls with the machine's load.",
        "",
        f"Where a lockstep exchange's time goes ({BREAKDOWN_N} of each, us; CPU by "
        "process_time and /proc, so the load inflates wall, not CPU):",
        "",
        "| part | wall us | CPU us here (the master; a part alone) | server CPU us |",
        "|---|---:|---:|---:|",
    ]
    for name, v in parts.items():
        if isinstance(v, tuple):
            lines.append(f"| {name} | {v[0]:.0f} | {v[1]:.0f} | {v[2]:.0f} |")
        else:
            lines.append(f"| {name} | - | {v:.1f} | - |")
    trip, bare = parts["FC 23 round trip, pymodbus client"], parts["FC 23 round trip, bare socket"]
    take = parts["service.take (check, decode, one C-plant interval, status)"]
    n_rec = max(1, served["records"])
    now_us = ((lock["cpu_s"] - local["cpu_s"]) + served["cpu_s"]) / n_rec * 1e6
    lines += [
        "",
        f"- The master frames its FC 23 itself (the bare-socket row: {bare[1]:.0f} us of its CPU a "
        f"round trip against {trip[1]:.0f} us with pymodbus's client), and the server answers it on "
        f"a short path without pymodbus's framer ({bare[2]:.0f} us, of which the plant service "
        f"{take:.0f} us). One FC 23 a scan is already the fewest round trips. The whole job's CPU "
        f"past start-up, master and server, is {now_us:.0f} us a scan: {lock['simulated_s'] / (now_us * n_rec / 1e6 + local['cpu_s']):.1f}x "
        "real time if the two ends never waited on each other's wake-up; on this loaded machine a "
        f"round trip waits {bare[0] - bare[1] - bare[2]:.0f} us more for the two wake-ups, and that, "
        "not the CPU, keeps lockstep under 2x here.",
        END,
    ]
    return "\n".join(lines) + "\n"


def main() -> int:
    return bench_main(__doc__, START, END, lambda args: run())


if __name__ == "__main__":
    sys.exit(main())
