"""The command line's option types and the options several commands share, each defined once.

A command module's ``register(sub)`` adds its subcommands with these helpers, so ``--force``, ``--out``,
``--no-progress``, ``--workers``/``--scheduler``/``--verbose``, ``--gains``, ``--plan`` and ``--controller-model`` read and
say the same everywhere; ``--runs``, ``--trials`` and the other counts have their own types and messages.
"""

from __future__ import annotations

import argparse

import numpy as np

__all__ = ["positive_float", "reserve_fraction", "count", "scenario_argument", "out_option", "force_option",
           "progress_option", "dask_options", "gains_option", "plan_option", "controller_model_option", "seed_option"]


def positive_float(text: str) -> float:
    """argparse type: the option's ``text`` as a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a finite number > 0")
    return value


def reserve_fraction(text: str) -> float:
    """argparse type: the option's ``text`` as a fraction of the torque limit in [0, 0.5)."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value < 0.5:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a fraction of the torque limit in [0, 0.5)")
    return value


def count(what: str):
    """argparse type of a count of ``what`` (``"perturbed case"``, ``"trial"``, ``"worker process"``...): an integer >= 1."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer (a number of {what}s)") from None
        if value < 1:
            raise argparse.ArgumentTypeError(f"{text!r}: expected at least 1 {what}")
        return value

    parse.__name__ = f"number of {what}s"  # argparse names the type in its own messages
    return parse


def scenario_argument(p: argparse.ArgumentParser, what: str = "") -> None:
    """The positional scenario of the subcommand ``p``: a TOML file or a shipped scenario's name; ``what`` it is for."""
    extra = f" ({what})" if what else ""
    p.add_argument("scenario", help=f"a scenario TOML file{extra}, or a shipped one: scenario1, scenario2, identification, delta")


def out_option(p: argparse.ArgumentParser, help: str, required: bool = True) -> None:
    """``--out DIR`` of ``p``: where the command writes (checked before the work starts); its ``help``, ``required`` or not."""
    p.add_argument("--out", required=required, default=None, help=help)


def force_option(p: argparse.ArgumentParser, what: str = "the earlier results in --out") -> None:
    """``--force`` of ``p``: replace ``what`` is there (never without it)."""
    p.add_argument("--force", action="store_true", help=f"replace {what}")


def progress_option(p: argparse.ArgumentParser) -> None:
    """``--no-progress`` of ``p``: no progress bar (tqdm)."""
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def seed_option(p: argparse.ArgumentParser, help: str) -> None:
    """``--seed N`` of ``p`` (an integer, default 0), with its ``help``."""
    p.add_argument("--seed", type=int, default=0, help=help)


def dask_options(p: argparse.ArgumentParser) -> None:
    """The options of ``p``, a command that runs on Dask."""
    g = p.add_argument_group("Dask")
    g.add_argument("--workers", type=count("worker process"), default=None, help="local Dask worker processes (default: all cores)")
    g.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler, e.g. tcp://host:8786")
    g.add_argument("--verbose", action="store_true", help="show the Dask workers' logs (default: quiet; a failed case is one line)")


def gains_option(p: argparse.ArgumentParser, shipped: bool = False) -> None:
    """``--gains FILE`` of ``p``: ``[gains.NAME]`` tables over the scenario's (a tuning's or a frontier point's gains.toml);
    ``shipped``: the shipped names are offered too."""
    names = ", or a shipped name: operating-point, erise+-robust (the T3KR's)" if shipped else ""
    p.add_argument("--gains", default=None, help=f"a TOML file of [gains.NAME] tables (e.g. a tuning's gains.toml){names}")


def plan_option(p: argparse.ArgumentParser, what: str) -> None:
    """``--plan FILE`` of ``p``: a ``plan.json`` (``t3kr plan``, a frontier point) or the shipped operating point; ``what``
    the command does with it."""
    p.add_argument("--plan", default=None, help=f"{what} this plan.json (from `t3kr plan`, a frontier point) or the shipped "
                                                "operating-point (the T3KR's) instead of the scenario's S-curve")


def controller_model_option(p: argparse.ArgumentParser, flag: str = "--controller-model") -> None:
    """The controllers' model option ``flag`` of ``p``: the T3KR's codourey or exact, another robot's exact, or
    identified:PATH."""
    p.add_argument(flag, default=None, help="the controllers' model: codourey or exact (the T3KR), exact (another robot), or "
                                            "identified:PATH (a `t3kr identify` model.toml); default: the scenario's")
