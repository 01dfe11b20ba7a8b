"""The ``t3kr`` command line: presents what the library computes (no computing here)."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from . import T3KR, T3KRError, describe

__all__ = ["main"]


def _cmd_model(args: argparse.Namespace) -> int:
    robot = T3KR.load()
    p = robot.params
    print("T3KR model parameters (SI units)")
    for name, value, unit, reason in describe(p):
        print(f"  {name:24s} {value!s:>10} {unit:9s} {reason}")
    lo, hi = robot.kinematics.workspace_box()
    rng = np.random.default_rng(0)
    X = lo + (hi - lo) * rng.random((20000, 4))
    cond = robot.kinematics.condition_number(robot.inverse_kinematics(X), X)
    print(f"\nworst cond(J) over the workspace box ({lo} .. {hi}), 20000 samples: {cond.max():.1f}")
    print(f"Codourey: m_tp = {p.m_tp:.4f} kg, i_tp = {p.i_tp:.6f} kg m^2, I_arm = {p.i_arm:.6f} kg m^2, m_req = {p.m_req:.4f} kg m")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``t3kr`` console script; returns the exit code."""
    parser = argparse.ArgumentParser(prog="t3kr", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("model", help="print the model's parameters, with the reason for every assumed value")
    args = parser.parse_args(argv)
    try:
        return {"model": _cmd_model}[args.command](args)
    except T3KRError as err:
        print(f"t3kr: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
