"""One sub-command of ``pickarm``: its name, help, arguments and what it runs."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Command:
    """A sub-command.  ``arguments`` adds its options to its parser; ``run``
    does the work and returns the exit status (0 success, 1 a finding such as
    a fault or a difference); errors a user can cause raise
    :class:`~codegen.errors.PickarmError` (exit status 2)."""

    name: str
    help: str
    description: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


#: The optional packages (``pyproject.toml``'s extras) a sub-command needs
#: beyond pickarm's own: ``make run`` installs without them (they are the
#: largest downloads), ``make test`` and ``make venv`` with them.
EXTRAS = {
    "sweep": ("dask", "distributed", "pyarrow", "optuna"),
    "fit": ("scipy",),
    "opcua": ("asyncua",),
}


def require_extra(extra: str, what: str) -> None:
    """Raise PickarmError naming the install line when a package of the
    ``extra`` is missing, before any work starts."""
    # start-up: importlib.util only for the commands that need an extra
    import importlib.util

    from codegen.errors import PickarmError

    missing = [name for name in EXTRAS[extra] if importlib.util.find_spec(name) is None]
    if missing:
        raise PickarmError(
            f"{what} needs the optional packages {', '.join(missing)}: "
            f"pip install -c constraints.txt -e '.[{extra}]' (make venv installs them)"
        )
