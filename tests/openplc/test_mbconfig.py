"""mbconfig.cfg: the map's file read back as OpenPLC reads it, what is
refused, and (with OpenPLC) that OpenPLC's own parser and master read it as
meant."""

from __future__ import annotations

import sys
import textwrap
from typing import Any

import pytest
from conftest import run_json

from codegen.errors import PickarmError
from runner.openplc.mbconfig import MasterConfig, SlaveDevice, Span, check, parse


def _device(**kw) -> SlaveDevice:
    base: dict[str, Any] = {
        "name": "pickarm plant",
        "host": "127.0.0.1",
        "port": 5020,
        "discrete_inputs": Span(0, 16),
        "coils": Span(0, 8),
        "input_registers": Span(0, 20),
        "holding_read": Span(100, 4),
        "holding_write": Span(200, 30),
    }
    base.update(kw)
    return SlaveDevice(**base)


def _values(text: str) -> dict[str, str]:
    out = {}
    for line in text.splitlines():
        if line and not line.startswith("#"):
            key, _, value = line.partition(" = ")
            assert value.startswith('"') and value.endswith('"'), line
            out[key] = value[1:-1]
    return out


def test_the_maps_file_reads_as_the_map():
    """The register map writes mbconfig.cfg; read back as OpenPLC reads it, it
    names the plant's two blocks and nothing else."""
    from runner.io import modbus_map as mm

    config = parse(mm.mbconfig("127.0.0.1", 5021, 20))
    check(config)
    (d,) = config.devices
    assert (config.polling_period_ms, d.host, d.port, d.slave_id) == (20, "127.0.0.1", 5021, 1)
    assert d.input_registers == Span(mm.STATUS.base, mm.STATUS.size)
    assert d.holding_write == Span(mm.COMMAND.base, mm.COMMAND.size)
    assert d.discrete_inputs == d.coils == d.holding_read == Span(0, 0)


@pytest.mark.parametrize(
    "text, message",
    [
        ('device0.name = "a"\nNum_Devices = "1"\n', "comes before Num_Devices"),
        ('Num_Devices = "1"\ndevice1.name = "a"\n', "before Num_Devices or past it"),
        ("Num_Devices = 1\n", "must be in double quotes"),
        ('Num_Devices = "1"\ndevice0.protocol = "RTU"\n', "is not a TCP device"),
        ('Num_Devices = "0"\nPolling = "5"\n', "unknown key 'Polling'"),
        ('Polling_Period = "10"\n', "no Num_Devices"),
    ],
)
def test_parse_refuses_what_openplc_would_misread(text, message):
    with pytest.raises(PickarmError, match=message):
        parse(text)


@pytest.mark.parametrize(
    "config, message",
    [
        (MasterConfig(()), "1-255 slave devices"),
        (MasterConfig((_device(),), polling_period_ms=0), "polling period must be 1-65535"),
        (MasterConfig((_device(),), timeout_ms=70000), "timeout must be 1-65535"),
        (MasterConfig((_device(port=0),)), "port 0 is not 1-65535"),
        (MasterConfig((_device(name='a"b'),)), "without a double quote"),
        (MasterConfig((_device(host="h" * 100),)), "must be 1-99 printable"),
        (MasterConfig((_device(input_registers=Span(0, 126)),)), "more than 125 items"),
        (MasterConfig((_device(holding_write=Span(65500, 100)),)), "runs past address 65535"),
        (
            MasterConfig(tuple(_device(name=f"d{i}", coils=Span(0, 150)) for i in range(3))),
            "450 bits out over all devices; OpenPLC's master buffers 400",
        ),
    ],
)
def test_refuses_what_openplc_cannot_take(config, message):
    with pytest.raises(PickarmError, match=message):
        check(config)


#: Run inside a loopback-only namespace: a listener stands where the slave
#: would be, the core starts with pickarm's mbconfig.cfg, and what the master
#: sends first is decoded (Modbus TCP: MBAP header, function, start, count).
_PROBE = textwrap.dedent(
    """
    import json, socket, struct, sys, tempfile
    from pathlib import Path
    from runner.io.modbus_map import mbconfig
    from runner.openplc.netns import bring_loopback_up
    from runner.openplc.runtime import Runtime

    bring_loopback_up()
    listener = socket.create_server(("127.0.0.1", 0))
    port = listener.getsockname()[1]
    with tempfile.TemporaryDirectory() as rundir:
        Path(rundir, "mbconfig.cfg").write_text(mbconfig("127.0.0.1", port, 20))
        with Runtime(Path(sys.argv[1]), Path(rundir)) as rt:
            listener.settimeout(5)
            conn, _ = listener.accept()
            conn.settimeout(5)
            head = conn.recv(12)
            conn.close()
            stats = rt.quit()
            log = rt.log()
    tid, proto, length, unit, fc, start, count = struct.unpack(">HHHBBHH", head)
    print(json.dumps({"unit": unit, "fc": fc, "start": start, "count": count,
                      "parsed": [l for l in log.splitlines() if l.startswith(("IR ", "HR "))],
                      "stats": stats is not None, "code": rt.proc.returncode}))
    """
)


def test_openplc_reads_it_as_written(openplc_core, netns, repo):
    got = run_json(
        [*netns, sys.executable, "-c", _PROBE, str(openplc_core.binary)], cwd=repo, timeout=60
    )
    from runner.io import modbus_map as mm

    # the master's first transaction: read the whole status block (FC 4) of unit 1
    first = (got["unit"], got["fc"], got["start"], got["count"])
    assert first == (mm.UNIT_ID, 4, mm.STATUS.base, mm.STATUS.size)
    assert got["parsed"] == [
        f"IR Start: {mm.STATUS.base}",
        f"IR Size: {mm.STATUS.size}",
        f"HR Start: {mm.COMMAND.base}",
        f"HR Size: {mm.COMMAND.size}",
    ]
    assert got["stats"] and got["code"] == 0
