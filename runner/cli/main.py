"""The ``pickarm`` command: one front for planning, code generation and simulation.

The sub-commands come from one declarative table, :data:`COMMANDS` (name ->
module and :class:`~runner.cli.command.Command` attribute, in the order of
the data flow); this module only assembles them and turns a
:class:`~codegen.errors.PickarmError` into one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
from typing import NoReturn

from codegen.errors import PickarmError

#: Every sub-command: name -> (module, attribute holding its Command).
COMMANDS = {
    "plan": ("runner.cli.plan", "PLAN"),
    "reproduce": ("runner.cli.plan", "REPRODUCE"),
    "figures": ("runner.cli.plan", "FIGURES"),
    "st": ("runner.cli.st", "ST"),
    "diff": ("runner.cli.st", "DIFF"),
    "xml": ("runner.cli.st", "XML"),
    "simulate": ("runner.cli.simulate", "SIMULATE"),
    "run": ("runner.cli.simulate", "RUN"),
    "motor": ("runner.cli.motor", "MOTOR"),
    "sweep": ("runner.cli.sweep", "SWEEP"),
    "prepare": ("runner.cli.prepare", "PREPARE"),
    "can": ("runner.cli.can", "CAN"),
    "plant": ("runner.cli.plant", "PLANT"),
    "commission": ("runner.cli.commission", "COMMISSION"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2, like every other error
        command = self.prog.partition(" ")[2]
        self.exit(2, f"pickarm: error: {command + ': ' if command else ''}{message}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every sub-command, or, with ``only`` (a name of
    :data:`COMMANDS`), of that one alone: a command's module imports what its
    options need (the configuration's records, the planner's choices), and a
    run of one command should not pay for the others' (``pickarm simulate``
    would import the planning commands' modules, a third of its start-up).
    The command line of a run names its command first, so the parser never
    has to tell it from another (``--help`` and an unknown name take the full
    parser)."""
    parser = _Parser(prog="pickarm", description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    subparsers.required = True
    for name, (module_name, attribute) in COMMANDS.items():
        if only is not None and name != only:
            continue
        command = getattr(importlib.import_module(module_name), attribute)
        sub = subparsers.add_parser(name, help=command.help, description=command.description)
        command.arguments(sub)
        sub.set_defaults(func=command.run)
    return parser


class Terminated(BaseException):
    """SIGTERM or SIGHUP arrived.  Raised in the main thread, it unwinds like
    KeyboardInterrupt, so every temporary file and build directory is removed
    on the way out (codegen.files, the caches)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


#: The signals turned into :class:`Terminated`.
CLEAN_EXIT_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


def _terminate(signum, frame) -> None:
    for s in CLEAN_EXIT_SIGNALS:  # a second signal must not cut the clean-up short
        signal.signal(s, signal.SIG_IGN)
    raise Terminated(signum)


def _install_signal_handlers() -> dict:
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {s: signal.signal(s, _terminate) for s in CLEAN_EXIT_SIGNALS}


def main(argv: list[str] | None = None) -> int:
    # Before numpy is imported: the planner's linear algebra is a few small
    # fits, and an OpenBLAS thread pool only costs start-up (its threads spin
    # at import: ~70 ms of a 2-core machine).  A user's own setting wins.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    previous = _install_signal_handlers()
    try:
        words = sys.argv[1:] if argv is None else argv
        parser = build_parser(words[0] if words and words[0] in COMMANDS else None)
        args = parser.parse_args(words)
        return int(args.func(args) or 0)
    except PickarmError as exc:
        print(f"pickarm: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print("pickarm: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print(f"pickarm: terminated by {signal.Signals(exc.signum).name}", file=sys.stderr)
        return 128 + exc.signum
    except SystemExit as exc:  # argparse: --help, a usage error
        return _exit_status(exc.code)
    except BrokenPipeError:
        return 0
    except MemoryError:
        print("pickarm: error: out of memory", file=sys.stderr)
        return 2
    except OSError as exc:  # an OS error no stage named (its file, if any, is in it)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"pickarm: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def entry() -> None:
    """The ``pickarm`` command: :func:`main`, then end the process without the
    interpreter's teardown.

    Freeing every module and object at exit costs 15-30 ms on this machine,
    a tenth of what a full-tray simulation may spend at 500x real time, and
    pickarm has nothing to finalise: every file it writes is closed and renamed
    into place before ``main`` returns, and it registers no exit handlers.  So
    the standard streams are flushed and the process ends with ``main``'s
    status.  An exception ``main`` does not turn into a message (a bug) still
    takes the normal way out, with its traceback.
    """
    status = main()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a reader that went away (`| head`)
            stream.flush()
    os._exit(status)


def _exit_status(code) -> int:
    """The status ``SystemExit(code)`` gives, as the interpreter computes it."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code & 0xFF
    print(code, file=sys.stderr)
    return 1


if __name__ == "__main__":
    entry()
