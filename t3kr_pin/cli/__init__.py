"""The ``t3kr`` command line: parse, dispatch, print — it runs the library's experiments and presents what they return.

One module per command group, each with a ``register(sub)`` that adds its subcommands and returns their functions:
:mod:`~t3kr_pin.cli.paper` (model, reproduce, budget, tune-delta, precompile), :mod:`~t3kr_pin.cli.runs` (check, plan,
simulate, view), :mod:`~t3kr_pin.cli.studies` (montecarlo, tune, frontier), :mod:`~t3kr_pin.cli.identify` and
:mod:`~t3kr_pin.cli.export`; the options several of them share are defined once in :mod:`~t3kr_pin.cli.options`.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

from t3kr_pin.cli import export, identify, paper, runs, studies
from t3kr_pin.cli.common import announce_compiling, show_warning, version
from t3kr_pin.errors import T3KRError

__all__ = ["main"]

#: The command groups, in the order ``t3kr --help`` lists them.
GROUPS = (paper, runs, studies, identify, export)


def _parse(argv: list[str] | None) -> tuple[argparse.Namespace, dict]:
    """The command line's arguments and ``{command: function}`` (argparse exits on ``--help`` and on a usage error)."""
    parser = argparse.ArgumentParser(prog="t3kr", description="Model, simulate and control parallel robots in pick-and-throw: "
                                     "the T3KR of the ERISE+ paper, and any closed chain a scenario names.")
    parser.add_argument("--version", action="version", version=f"t3kr (t3kr-pin) {version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    commands = {}
    for group in GROUPS:
        commands.update(group.register(sub))
    return parser.parse_args(argv), commands


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``t3kr`` console script; returns the exit code.

    A Ctrl-C at any point after the package's import, start-up imports included, ends the
    command with exit code 130 and one line on stderr.
    """
    args = None
    shown, warnings.showwarning = warnings.showwarning, show_warning
    try:
        args, commands = _parse(argv)
        announce_compiling(args.command)
        return commands[args.command](args)
    except T3KRError as err:
        print(f"t3kr: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        note = getattr(args, "on_interrupt", None) or "nothing was written, earlier results are unchanged"
        print(f"t3kr: interrupted; {note}", file=sys.stderr)
        if argv is None:  # the command itself: skip interpreter teardown, whose extension modules
            # (nanobind) report the objects an interrupted computation left behind, after our one line
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(130)
        return 130
    finally:
        warnings.showwarning = shown
