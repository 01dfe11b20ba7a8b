"""Figures like the paper's (Figs. 2–6). Each function returns a ``matplotlib.figure.Figure``.

No pyplot state and no saving here: the caller (CLI, notebook) shows or saves the figure.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["trajectory_3d", "cartesian_errors", "torques", "study_distributions", "failure_rate_against", "plan_comparison",
           "identification_validation", "excitation", "frontier"]

_COLORS = {"rise": "tab:blue", "ffpd": "tab:orange", "erise+": "tab:green", "erise+b": "tab:purple"}
_LABELS = {"rise": "RISE", "ffpd": "FFPD", "erise+": "ERISE+", "erise+b": "ERISE+b"}
# the three controllers' torques nearly coincide: wide solid, dashed, thin solid on top keep each visible
_STYLES = {"rise": {"lw": 1.8, "ls": "-"}, "ffpd": {"lw": 1.1, "ls": (0, (4, 2))}, "erise+": {"lw": 0.6, "ls": "-"}}


def _style(rec) -> dict:
    return {"color": _COLORS.get(rec.controller), "label": _label(rec), **_STYLES.get(rec.controller, {"lw": 0.8})}


def trajectory_3d(
    X, payload, flights, target, box=None, title="Pick-and-throw reference (Fig. 2)", picks=None, releases=None
) -> Figure:
    """3-D view of the TCP reference [m]: carried portions red, free portions green, flights dashed.

    Args:
        X: Reference TCP poses (n, ≥3) [m] in the base frame.
        payload: Whether an object is carried at each sample: a boolean mask (n,), or the carried
            mass [kg] (then > 0 counts as carrying; a 0 g object would not show).
        flights: Ballistic flights (objects with ``path`` (m, 3) [m]).
        target: The target point [m].
        box: Optional workspace bounds ``(lower, upper)`` [m] to draw as a wireframe.
        title: Figure title.
        picks, releases: Optional pick and release points (k, 3) [m] to mark.
    """
    fig = Figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    payload = np.asarray(payload)
    X, carried = np.asarray(X)[:, :3], (payload if payload.dtype == bool else payload > 0)
    for mask, color, label in ((carried, "red", "carrying"), (~carried, "green", "free")):
        seg = np.where(mask, 0.0, np.nan)
        ax.plot(X[:, 0] + seg, X[:, 1] + seg, X[:, 2] + seg, color=color, lw=1.5, label=label)
    for k, f in enumerate(flights):
        ax.plot(*f.path.T, "k--", lw=1, label="ballistic flights" if k == 0 else None)
    if picks is not None and len(picks):
        ax.scatter(*np.asarray(picks, dtype=float).T, color="red", marker="o", s=30, label="picks $P_1..P_n$")
    if releases is not None and len(releases):
        ax.scatter(*np.asarray(releases, dtype=float).T, color="k", marker="^", s=30, label="releases")
    ax.scatter(*np.asarray(target)[:, None], color="k", marker="x", s=60, label="target $P_f$")
    if box is not None:
        lo, hi = (np.asarray(b)[:3] for b in box)
        for a in range(3):
            for u in (0, 1):
                for w in (0, 1):
                    p = np.array([lo, hi])
                    idx = [i for i in range(3) if i != a]
                    line = np.array([lo, lo], dtype=float)
                    line[:, a] = p[:, a]
                    line[:, idx[0]] = (lo, hi)[u][idx[0]]
                    line[:, idx[1]] = (lo, hi)[w][idx[1]]
                    ax.plot(*line.T, color="0.7", lw=0.6)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    return fig


def _label(rec) -> str:
    """Legend entry of a run record; a failed run says so (its curves are diagnosis, not a result)."""
    name = _LABELS.get(rec.controller, rec.controller)
    return f"{name} (FAILED)" if getattr(rec, "failed", False) else name


def cartesian_errors(records, title="Cartesian tracking errors") -> Figure:
    """TCP position errors [mm] along x, y, z vs time [s] for each of ``records`` (run records with results; Figs. 3 and 5), under ``title``."""
    fig = Figure(figsize=(8, 7))
    axes = fig.subplots(3, 1, sharex=True)
    for rec in records:
        r = rec.result
        if r is None:  # stopped as diverged: nothing to draw
            continue
        ex = 1e3 * r.e_x
        for a, ax in enumerate(axes):
            ax.plot(r.t, ex[:, a], **_style(rec))
    for a, ax in enumerate(axes):
        ax.set_ylabel(f"$e_{'xyz'[a]}$ [mm]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def torques(records, limit: float, title="Control input torques (motor side)") -> Figure:
    """Applied motor-side torques [N·m] of each joint vs time [s] for each of ``records``, with the ±``limit``
    [N·m] drawn (Figs. 4 and 6), under ``title``; beside each joint, every controller's torque less the last
    record's (the three controllers' torques differ by a few percent of the limit: on one axis they would
    sit on each other). The legend is the figure's, above the panels, so it covers no curve."""
    runs = [rec for rec in records if rec.result is not None]
    n = runs[0].result.tau.shape[1] if runs else 4  # the robot's joints
    fig = Figure(figsize=(11, 2.1 * n + 0.1))
    axes = fig.subplots(n, 2, sharex=True, gridspec_kw={"width_ratios": [3, 2]}, squeeze=False)
    base = runs[-1] if runs else None
    for rec in runs:
        r = rec.result
        motor = r.tau / r.gear_ratio
        for j in range(n):
            axes[j, 0].plot(r.t, motor[:, j], **_style(rec))
            if rec is not base and base.result.t.shape == r.t.shape:
                axes[j, 1].plot(r.t, motor[:, j] - base.result.tau[:, j] / base.result.gear_ratio, **_style(rec))
    for j in range(n):
        for s in (-1, 1):
            axes[j, 0].axhline(s * limit, color="r", ls="--", lw=0.8)
        axes[j, 0].set_ylabel(f"$\\Gamma_{j + 1}$ [N m]")
        axes[j, 1].set_ylabel(f"$\\Gamma_{j + 1} - \\Gamma_{j + 1}$({_label(base) if base else ''}) [N m]", fontsize=8)
        for ax in axes[j]:
            ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.suptitle(f"{title}\nmotor limit ±{limit:.4g} N m (red dashes)", fontsize=11)
    top = 1.0 - 0.6 / fig.get_figheight()  # the title and the legend keep the same height above the panels
    fig.legend(handles, labels, loc="upper center", ncol=len(labels) or 1, fontsize=8, bbox_to_anchor=(0.5, top + 0.015), frameon=False)
    fig.tight_layout(rect=(0, 0, 1, top))
    return fig


def study_distributions(rows, controllers, title="Monte Carlo: tracking error per controller") -> Figure:
    """Box plots of RMSE_x [mm] (log scale) per controller over the runs that count, with the failure count.

    ``rows`` are a study's ``runs.csv`` rows, ``controllers`` the order to show them in, ``title`` the figure's.
    """
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    data, labels = [], []
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        ok = [float(r["rmse_x_mm"]) for r in mine if not r["failed"]]
        data.append(ok if ok else [np.nan])
        labels.append(f"{_LABELS.get(c, c)}\n{len(mine) - len(ok)} failed of {len(mine)}")
    ax.boxplot(data, whis=(5, 95), showfliers=True)
    ax.set_xticks(range(1, len(labels) + 1), labels)
    ax.set_yscale("log")
    ax.set_ylabel("RMSE$_x$ [mm] (whiskers: 5-95 %)")
    ax.grid(alpha=0.3, which="both")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def failure_rate_against(rows, controllers, parameter: str, bins: int = 6, unit: str = "") -> Figure:
    """Failure rate [%] of each of ``controllers`` against the sampled ``parameter`` of a study's ``rows``
    (``bins`` equal-count bins; ``unit`` labels the axis)."""
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    x = np.array([float(r[parameter]) for r in rows])
    edges = np.unique(np.quantile(x, np.linspace(0, 1, bins + 1)))
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        xs = np.array([float(r[parameter]) for r in mine])
        f = np.array([bool(r["failed"]) for r in mine])
        idx = np.clip(np.searchsorted(edges, xs, side="right") - 1, 0, len(edges) - 2)
        rate = [100 * f[idx == b].mean() if np.any(idx == b) else np.nan for b in range(len(edges) - 1)]
        ax.plot(0.5 * (edges[1:] + edges[:-1]), rate, "o-", color=_COLORS.get(c), label=_LABELS.get(c, c))
    ax.set_xlabel(f"{parameter}" + (f" [{unit}]" if unit and unit != "-" else ""))
    ax.set_ylabel("failure rate [%]")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle(f"Failures against {parameter}", fontsize=11)
    fig.tight_layout()
    return fig


def plan_comparison(plans, limit: float, title="Planned cycles") -> Figure:
    """Compare planned cycles: TCP speed [m/s], acceleration norm [m/s²], largest |motor torque| [N·m]
    against the ±``limit`` [N·m], vs time [s]; and the paths in 3-D [m] (base frame).

    Args:
        plans: ``(label, t, X, Xd, Xdd, tau_motor)`` per plan: times (n,) [s], TCP pose, velocity and
            acceleration (n, ≥3) and motor torques (n, dof) [N·m].
        limit: The motor torque limit [N·m].
        title: Figure title.
    """
    fig = Figure(figsize=(11, 8))
    gs = fig.add_gridspec(3, 2, width_ratios=[1.6, 1.0])
    ax_v, ax_a, ax_t = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[2, 0])
    ax_p = fig.add_subplot(gs[:, 1], projection="3d")
    for label, t, X, Xd, Xdd, tau in plans:
        line = ax_v.plot(t, np.linalg.norm(Xd[:, :3], axis=1), lw=1.0, label=label)[0]
        c = line.get_color()
        ax_a.plot(t, np.linalg.norm(Xdd[:, :3], axis=1), lw=0.9, color=c)
        ax_t.plot(t, np.abs(tau).max(axis=1), lw=0.9, color=c)
        ax_p.plot(X[:, 0], X[:, 1], X[:, 2], lw=1.0, color=c)
    ax_t.axhline(limit, color="r", ls="--", lw=0.8)
    ax_v.set_ylabel("|TCP velocity| [m/s]")
    ax_a.set_ylabel("|TCP acceleration| [m/s²]")
    ax_t.set_ylabel("max |motor torque| [N m]")
    ax_t.set_xlabel("t [s]")
    for ax in (ax_v, ax_a, ax_t):
        ax.grid(alpha=0.3)
    ax_v.legend(fontsize=8, loc="upper right")
    ax_p.set_xlabel("x [m]")
    ax_p.set_ylabel("y [m]")
    ax_p.set_zlabel("z [m]")
    ax_p.set_title("TCP paths", fontsize=10)
    fig.suptitle(f"{title}\nmotor limit {limit:.4g} N m (red dashes)", fontsize=11)
    fig.tight_layout()
    return fig


def identification_validation(t, measured, predicted, error_pct: float, title="Cross-validation on the pick-and-throw cycle") -> Figure:
    """Measured and predicted joint torques [N·m] against time [s] (one panel per joint, the error below each).

    Args:
        t: Times [s] (m,); measured, predicted: torques (m, n) [N·m, joint side].
        error_pct: The RMS error in % of the RMS torque, for the title.
        title: Figure title.
    """
    n = measured.shape[1]
    fig = Figure(figsize=(10, 2 * n))
    axes = fig.subplots(n, 2, sharex=True, gridspec_kw={"width_ratios": [3, 2]}, squeeze=False)
    for j in range(n):
        axes[j, 0].plot(t, measured[:, j], color="k", lw=1.4, label="measured (filtered)")
        axes[j, 0].plot(t, predicted[:, j], color="tab:orange", lw=0.8, ls="--", label="identified model")
        axes[j, 1].plot(t, measured[:, j] - predicted[:, j], color="tab:red", lw=0.7)
        axes[j, 0].set_ylabel(f"$\\tau_{j + 1}$ [N m]")
        axes[j, 1].set_ylabel("measured − model [N m]", fontsize=8)
        for ax in axes[j]:
            ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8, loc="upper right")
    fig.suptitle(f"{title}: RMS error {error_pct:.2f} % of the RMS torque", fontsize=11)
    fig.tight_layout()
    return fig


def excitation(t, q, X, title="Optimised excitation") -> Figure:
    """The exciting motion: joint angles [rad] and the TCP position [m] against time [s].

    Args:
        t: Times [s] (m,); q: joint angles (m, n) [rad]; X: tool positions (m, 3) or T3KR poses (m, 4) [m, rad].
        title: Figure title.
    """
    fig = Figure(figsize=(10, 5))
    a, b = fig.subplots(1, 2)
    for j in range(q.shape[1]):
        a.plot(t, q[:, j], lw=1.0, label=f"$q_{j + 1}$")
    a.set_xlabel("t [s]")
    a.set_ylabel("joint angle [rad]")
    a.legend(fontsize=8)
    for i, name in enumerate(("x", "y", "z")):
        b.plot(t, X[:, i], lw=1.0, label=name)
    if X.shape[1] > 3:  # the T3KR's nacelle angle
        b.plot(t, X[:, 3], lw=1.0, ls="--", label="ψ [rad]")
    b.set_xlabel("t [s]")
    b.set_ylabel("TCP [m]")
    b.legend(fontsize=8)
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig



def frontier(rows, title="Throughput against landing precision (held-out cases)", goal=None) -> Figure:
    """Throws per minute against the landing miss's p95 [mm] of each frontier point (``frontier.csv`` rows), per
    controller: filled where no held-out case failed (the frontier's points joined), crosses where some did,
    labelled with the failure rate. ``title``: the figure's; ``goal``: ``(throws/min, p95 mm)`` drawn as the corner to reach."""
    fig = Figure(figsize=(7.5, 4.5))
    ax = fig.add_subplot()
    for c in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == c and r["landing_mm_p95"] not in (None, "")]
        ok = sorted((r for r in mine if float(r["failure_rate"]) == 0), key=lambda r: float(r["throws_per_minute"]))
        bad = [r for r in mine if float(r["failure_rate"]) > 0]
        color = _COLORS.get(c)
        on = [r for r in ok if str(r.get("on_frontier")) in ("True", "true")]
        ax.plot([float(r["throws_per_minute"]) for r in on], [float(r["landing_mm_p95"]) for r in on], "-", color=color, alpha=0.6)
        ax.plot([float(r["throws_per_minute"]) for r in ok], [float(r["landing_mm_p95"]) for r in ok], "o", color=color,
                label=f"{_LABELS.get(c, c)} ({len(ok)} points, no failure)")
        if bad:
            ax.plot([float(r["throws_per_minute"]) for r in bad], [float(r["landing_mm_p95"]) for r in bad], "x", color=color,
                    ms=8, label=f"{_LABELS.get(c, c)}: held-out failures")
            for r in bad:
                ax.annotate(f"{100 * float(r['failure_rate']):.0f} %", (float(r["throws_per_minute"]), float(r["landing_mm_p95"])),
                            fontsize=7, xytext=(3, 3), textcoords="offset points", color=color)
    if goal is not None:
        ax.axvline(goal[0], color="0.5", ls=":", lw=1)
        ax.axhline(goal[1], color="0.5", ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("throughput [throws/min]")
    ax.set_ylabel("landing miss p95 [mm]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig
