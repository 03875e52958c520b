"""The soft PLC on CAN: its host interface and CiA 402 drives.

The PLC's interface to a host is ``plc/can/pickarm.dbc`` (J1939-style 29-bit
identifiers at 250 kbit/s); its signals are located variables of
``plc/softplc/softplc.st`` and the portable ST that handles them is
``plc/pa_host.st``.  One module per concept:

- :mod:`runner.can.codec`: the DBC through cantools, checked against the I/O map;
- :mod:`runner.can.interfaces`: python-can interfaces by name (``--can``), opened;
- :mod:`runner.can.stack`: the soft PLC's CAN stack (mailbox, cyclic and event
  frames, counters, bus state);
- :mod:`runner.can.host`: the hosts a simulation runs (the operator's script as
  command frames, a recorded log replayed);
- :mod:`runner.can.faults`: bus faults injected in simulated time;
- :mod:`runner.can.trace`: trace files by suffix (python-can's writers and
  readers) and ``pickarm can decode``;
- :mod:`runner.can.link`: all of it tied to the scan loop (both loops);
- :mod:`runner.can.cia402`: CiA 402 drives (the emulated ``LocalNode`` and its
  EDS, the ``BaseNode402`` master, the plant they make).

python-can, cantools and canopen are imported only by these modules, and
these only when a run uses CAN, so a run without CAN does not pay for them
(nor for :mod:`logging`, which they log through: :func:`quiet_libraries`).
"""

import logging

from runner import PLC_DIR

#: The libraries whose log records must not reach stderr on their own
#: (python-can's writers and buses, canopen's nodes, cantools): what matters of
#: theirs pickarm reports itself, in its one line or its report.
QUIET_LOGGERS = ("can", "canopen", "cantools")


def quiet_libraries() -> None:
    """A handler for each library logger, so that logging's last resort (a
    warning straight to stderr, with no pickarm: prefix) never prints their
    records; a program embedding pickarm may still configure them.  Called
    when this package loads, before any module of it imports a library."""
    for name in QUIET_LOGGERS:
        logger = logging.getLogger(name)
        if not any(isinstance(h, logging.NullHandler) for h in logger.handlers):
            logger.addHandler(logging.NullHandler())


quiet_libraries()

#: The PLC's CAN interface.
DBC_PATH = PLC_DIR / "can" / "pickarm.dbc"
