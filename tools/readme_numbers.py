"""The numbers the README and the documentation pages quote, computed by the same functions the commands use.

Run: ``python tools/readme_numbers.py`` prints every value and table;
``python tools/readme_numbers.py --write`` puts them into README.md and docs/*.md.

In those files a value sits between ``<!--v:name-->`` and ``<!--/v-->`` (inline) and a table
between ``<!--b:name-->`` and ``<!--/b-->`` (its own lines); markdown shows neither comment.
``tests/docs/test_readme.py`` fails when the pages and this script disagree. Timings are not here:
they depend on the machine, and the pages state the machine beside them.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: Every page that may quote a computed number: the README and the documentation site's pages.
PAGES = (README, *sorted((ROOT / "docs").glob("*.md")))
_VALUE = re.compile(r"<!--v:([a-z0-9-]+)-->(.*?)<!--/v-->")
_BLOCK = re.compile(r"<!--b:([a-z0-9-]+)-->\n(.*?)\n<!--/b-->", re.DOTALL)
_NAMES = {"rise": "RISE", "ffpd": "FFPD", "erise+": "ERISE+"}
_G = {"scenario1": "4.2 G", "scenario2": "9 G"}
_EFFECTS = {
    "all effects (default)": "none (default)",
    "no I_arm error": "25 % I_arm error",
    "payload told to the controller": "unmodelled payload (controller told)",
    "exact model in the controller": "Codourey structure (exact model in the controller)",
    "no friction": "friction",
    "no measurement noise": "measurement noise",
    "sampling 0.1 ms": "sampling (0.1 ms instead of 0.4 ms)",
}


def _table3(rows, variant: str) -> str:
    out = [
        "| scenario | controller | RMSE_x [mm] | paper | ratio | RMSE_q [deg] | paper | ratio | peak motor torque [N m] | mean landing miss [mm] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in (r for r in rows if r["variant"] == variant):
        s = r["scenario"][-1]
        if r["row"] in _NAMES:
            if r["failed"]:
                out.append(f"| {s} ({_G[r['scenario']]}) | {_NAMES[r['row']]} | failed: {r['failure']} | | | | | | | |")
                continue
            out.append(
                f"| {s} ({_G[r['scenario']]}) | {_NAMES[r['row']]} | {r['rmse_x_mm']:.4f} | {r['paper_rmse_x_mm']:.4f} | "
                f"{r['ratio_x']:.2f} | {r['rmse_q_deg']:.5f} | {r['paper_rmse_q_deg']:.4f} | {r['ratio_q']:.2f} | "
                f"{r['torque_peak_motor']:.1f} | {r['mean_miss_mm']:.1f} |"
            )
        else:
            x = "-" if r["failed"] else f"{r['imp_x_pct']:.1f} %"
            q = "-" if r["failed"] else f"{r['imp_q_pct']:.1f} %"
            out.append(f"| {s} | {r['row']} | {x} | {r['paper_imp_x_pct']:.1f} % | | {q} | {r['paper_imp_q_pct']:.1f} % | | | |")
    return "\n".join(out)


def _faithful(rows) -> str:
    out = ["| scenario | RISE RMSE_x / RMSE_q | FFPD | ERISE+ | paper RISE / FFPD / ERISE+ (mm) |", "|---|---|---|---|---|"]
    for s in ("scenario1", "scenario2"):
        cells = []
        for c in ("rise", "ffpd", "erise+"):
            r = next(r for r in rows if r["variant"] == "codourey" and r["scenario"] == s and r["row"] == c)
            unit = " mm" if c == "rise" else ""
            cells.append("failed" if r["failed"] else f"{r['rmse_x_mm']:.4f}{unit} / {r['rmse_q_deg']:.3g}°")
        paper = " / ".join(
            f"{next(r for r in rows if r['variant'] == 'codourey' and r['scenario'] == s and r['row'] == c)['paper_rmse_x_mm']:.4f}"
            for c in ("rise", "ffpd", "erise+")
        )
        out.append(f"| {s[-1]} | " + " | ".join(cells) + f" | {paper} |")
    return "\n".join(out)


def _budget(rows) -> str:
    cols = [(s, c) for s in ("scenario1", "scenario2") for c in ("rise", "ffpd", "erise+")]
    out = ["| effect switched off | " + " | ".join(f"{_NAMES[c]} s{s[-1]}" for s, c in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for effect, label in _EFFECTS.items():
        cells = []
        for s, c in cols:
            r = next(r for r in rows if r["scenario"] == s and r["effect"] == effect and r["controller"] == c)
            if r["failed"]:
                cells.append("failed")
                continue
            text = _sig3(r["rmse_x_mm"])
            change = r["change_x_pct"] if r["change_x_pct"] is not None else 0.0
            if abs(change) >= 1.0:
                text += f" ({change:+.0f} %)".replace("-", "−")
            cells.append(text)
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def _sig3(x: float) -> str:
    """Three significant digits, trailing zeros kept (0.320, 0.0956)."""
    return np.format_float_positional(x, precision=3, unique=False, fractional=False, trim="k")


def compute(workers: int | None = None) -> tuple[dict[str, str], dict[str, str]]:
    """``(values, blocks)``: every quoted number, formatted as the README writes it."""
    from t3kr_pin import T3KR
    from t3kr_pin.experiments import load_scenario, plan_scenario
    from t3kr_pin.experiments.reproduce import error_budget, reproduce, table_rows
    from t3kr_pin.trajectories import sampled_release_misses, time_optimal_cycle

    robot = T3KR.load()
    values, blocks = {}, {}
    rep = reproduce(workers=workers, keep_result=False)
    rows = table_rows(rep)
    blocks["table3-exact"] = _table3(rows, "exact")
    blocks["table3-faithful"] = _faithful(rows)
    ctrl = [r for r in rows if r["row"] in _NAMES and not r["failed"]]
    e = [v for r in ctrl if r["row"] == "erise+" for v in (r["ratio_x"], r["ratio_q"])]
    o = [v for r in ctrl if r["row"] != "erise+" for v in (r["ratio_x"], r["ratio_q"])]
    imp = [v for r in rows if r["row"].startswith("IMP") and not r["failed"] for v in (r["imp_x_pct"], r["imp_q_pct"])]
    values["erise-ratio"] = f"{min(e):.1f}–{max(e):.1f}"
    values["others-ratio"] = f"{min(o):.0f}–{max(o):.0f}"
    values["improvement"] = f"{min(imp):.0f}–{max(imp):.0f}"
    values["peak-motor"] = f"{max(r['torque_peak_motor'] for r in ctrl):.1f}"
    blocks["budget"] = _budget(error_budget(workers=workers))
    cond, _ = robot.kinematics.worst_condition_number()
    values["cond-j"] = f"{cond:.1f}"
    med, worst = robot.codourey_inertia_gap()
    values["codourey-m-median"], values["codourey-m-max"] = f"{100 * med:.1f}", f"{100 * worst:.1f}"
    dyn = robot.dynamics("exact", backend="closed_form")
    unaligned, pads = [], []
    for name in ("scenario1", "scenario2"):
        sc = load_scenario(name)
        plan, ref = plan_scenario(sc)
        T = sc.plant.control_period
        fast = time_optimal_cycle(robot.kinematics, plan, dyn, time_step=T)
        fastest = time_optimal_cycle(robot.kinematics, plan, dyn, time_step=None)
        unaligned += sampled_release_misses(robot.kinematics, fastest.sample(T), sc.target)
        pads.append(fast.alignment_padding)
        tau = np.array([dyn.with_payload(m).inverse_dynamics(a, b, c) for a, b, c, m in zip(ref.q, ref.qd, ref.qdd, ref.payload)])
        s = name[-1]
        values[f"cycle-s{s}"] = f"{plan.duration:.3f}"
        values[f"cycle-s{s}-topp"] = f"{fast.duration:.3f}"
        values[f"reference-peak-s{s}"] = f"{np.abs(tau).max() / robot.params.gear_ratio:.1f}"
    values["unaligned-miss"] = f"{1e3 * min(unaligned):.1f}–{1e3 * max(unaligned):.0f}"
    values["alignment-ms"] = f"{1e3 * max(pads):.2f}"
    return values, blocks


def fill(text: str, values: dict[str, str], blocks: dict[str, str]) -> str:
    """``text`` with every marked value and block replaced by the computed one."""
    text = _VALUE.sub(lambda m: f"<!--v:{m[1]}-->{values[m[1]]}<!--/v-->", text)
    return _BLOCK.sub(lambda m: f"<!--b:{m[1]}-->\n{blocks[m[1]]}\n<!--/b-->", text)


def marked(text: str) -> tuple[dict[str, str], dict[str, str]]:
    """The values and blocks as ``text`` (README.md) has them."""
    return {m[1]: m[2] for m in _VALUE.finditer(text)}, {m[1]: m[2] for m in _BLOCK.finditer(text)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="update README.md in place")
    args = p.parse_args(argv)
    values, blocks = compute()
    if args.write:
        for page in PAGES:
            text = page.read_text()
            if fill(text, values, blocks) != text:
                page.write_text(fill(text, values, blocks))
                print(f"updated {page}")
        return 0
    for k, v in values.items():
        print(f"{k}: {v}")
    for k, v in blocks.items():
        print(f"\n[{k}]\n{v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
