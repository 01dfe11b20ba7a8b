"""Judging a finished run: blow-ups the joint-error guard does not stop, and saturation warnings.

A run can stay within the 0.2 rad joint-error guard and still be no result: a law that commands
1e10 N·m is clipped at the motor limit and drags the robot along somewhere near the path. The
criteria of :class:`~t3kr_pin.params.FailureCriteria` turn such runs into failures with a
reason and a time; the summaries then report the failure instead of an RMSE.
"""

from __future__ import annotations

import numpy as np

from t3kr_pin.params import FailureCriteria

__all__ = ["assess"]


def _first_run_of(mask: np.ndarray, length: int) -> int | None:
    """First index where ``mask`` (n,) holds for ``length`` samples in a row, or None."""
    if length <= 1:
        idx = np.flatnonzero(mask)
        return int(idx[0]) if idx.size else None
    count = np.convolve(mask.astype(np.int64), np.ones(length, dtype=np.int64), mode="valid")
    idx = np.flatnonzero(count == length)
    return int(idx[0]) if idx.size else None


def assess(
    t: np.ndarray,
    tau_cmd: np.ndarray,
    saturated: np.ndarray,
    e_x: np.ndarray,
    limit: float,
    criteria: FailureCriteria,
) -> tuple[str, float | None, tuple[str, ...]]:
    """``(failure, time, warnings)`` of a run; ``failure`` is ``""`` if the run counts.

    Args:
        t: Sample times (n,) [s].
        tau_cmd: Commanded joint torques (n, 4) [N·m].
        saturated: Saturation mask (n, 4).
        e_x: Cartesian position error (n, 3) [m].
        limit: Joint-side torque limit [N·m].
        criteria: The thresholds.
    """
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    failures = []
    k = _first_run_of(np.any(np.abs(tau_cmd) > criteria.overload_factor * limit, axis=1),
                      max(1, int(round(criteria.overload_time / dt))))
    if k is not None:
        peak = float(np.abs(tau_cmd).max())
        failures.append((k, f"commanded torque above {criteria.overload_factor:g}x the limit ({limit:g} N m) for "
                            f"{1e3 * criteria.overload_time:g} ms from t = {t[k]:.4f} s (peak {peak:.3g} N m): the law asks far more than the motors can give"))
    n_sat = max(1, int(round(criteria.saturation_time / dt)))
    for j in range(saturated.shape[1]):
        k = _first_run_of(saturated[:, j], n_sat)
        if k is not None:
            failures.append((k, f"joint {j + 1} saturated for {1e3 * criteria.saturation_time:g} ms without a break "
                                f"from t = {t[k]:.4f} s: control authority lost"))
            break
    err = np.linalg.norm(e_x, axis=1)
    over = np.flatnonzero(err > criteria.max_tcp_error)
    if over.size:
        k = int(over[0])
        failures.append((k, f"TCP {1e3 * err.max():.1f} mm off the path (limit {1e3 * criteria.max_tcp_error:g} mm), "
                            f"first beyond it at t = {t[k]:.4f} s"))
    warnings = []
    frac = float(np.mean(np.any(saturated, axis=1)))
    if frac > criteria.saturation_warning:
        warnings.append(f"saturated on {100 * frac:.1f} % of the samples (warning above "
                        f"{100 * criteria.saturation_warning:g} %)")
    if not failures:
        return "", None, tuple(warnings)
    k, reason = min(failures)
    return reason, float(t[k]), tuple(warnings)
