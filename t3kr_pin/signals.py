"""What every controller exchanges with the loop (shared by layers 1 and 2).

:class:`Measurement` and :class:`Setpoint` are the signals; :class:`CompiledLaw` describes a
control law written once as a compiled function, which both the controller object and the
simulator's compiled loop call.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from t3kr_pin.errors import ArgumentError

__all__ = ["Measurement", "Setpoint", "ModelPoint", "CompiledLaw", "LAW_ARGUMENTS", "is_compiled"]


class Measurement(NamedTuple):
    """What the controller sees: measured angles ``q`` [rad] and estimated rates ``qd`` [rad/s]."""

    q: np.ndarray
    qd: np.ndarray


class Setpoint(NamedTuple):
    """Desired angles [rad], rates [rad/s] and accelerations [rad/s²] at one control instant."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


def is_compiled(fn) -> bool:
    """Whether ``fn`` is a numba-compiled (``@njit``) function, which the simulator's compiled loop can call."""
    from numba.core.registry import CPUDispatcher  # here: importing the signals loads no numba

    return isinstance(fn, CPUDispatcher)


#: The arguments of a law's ``step``, in order (see :class:`CompiledLaw`).
LAW_ARGUMENTS = ("gains", "state", "t", "reset", "e", "ed", "qd_meas", "qd_des", "qdd_des", "M", "C", "G", "tau")


class ModelPoint(IntEnum):
    """Where a law wants its model terms ``M, C, G`` evaluated."""

    #: No model: ``M, C, G`` are passed as zeros.
    NONE = 0
    #: At the measured angles and estimated rates (PD+, CT, ERISE+).
    MEASURED = 1
    #: At the desired angles and rates (FFPD's feedforward).
    DESIRED = 2


@dataclass(frozen=True)
class CompiledLaw:
    """A control law written once, as a function over explicit state and evaluated model terms.

    ``step(gains, state, t, reset, e, ed, qd_meas, qd_des, qdd_des, M, C, G, tau)`` writes the
    joint-side torque [N·m] into ``tau`` (n,) and updates ``state`` in place; it returns
    nothing. ``gains`` is any structure the law reads (a NamedTuple of arrays and floats);
    ``state`` is a float array of :meth:`state_length` values, set by the law itself when ``reset``
    is true (the first sample, at ``t`` = t0 [s]). ``e = q_d − q_meas`` [rad] and
    ``ed = q̇_d − q̇_est`` [rad/s] are the errors, ``qd_meas`` the estimated rate [rad/s],
    ``qd_des``, ``qdd_des`` the desired rate and acceleration; ``M`` (n, n) [kg·m²], ``C``
    (n, n) [N·m·s/rad], ``G`` (n,) [N·m] are the controller model's terms at ``model_point``
    (zeros for :attr:`ModelPoint.NONE`).

    Attributes:
        step: The law; an ``@numba.njit`` function runs inside the simulator's compiled loop,
            a plain Python function only in the Python loop. A law that allocates nothing
            runs fastest compiled with ``@njit(_nrt=False)`` (no reference counting), as the
            built-in laws are.
        state_size: Length of the law's state vector (the part that does not grow with the joints).
        state_per_joint: Further state values per actuated joint (RISE keeps three: ``ν``, ``f_{k−1}``, ``e2(t0)``).
        model_point: A :class:`ModelPoint` value.
    """

    step: Callable
    state_size: int = 0
    model_point: int = ModelPoint.NONE
    state_per_joint: int = 0

    def state_length(self, n: int) -> int:
        """Length of the state vector for ``n`` actuated joints: ``state_size + n·state_per_joint``."""
        return self.state_size + n * self.state_per_joint

    def __post_init__(self) -> None:
        # checked here, before numba types the law: a wrong signature would otherwise surface as a
        # page-long TypingError ("Cannot bind args ... too many positional arguments") at the first sample
        step = getattr(self.step, "py_func", self.step)  # a numba dispatcher keeps the Python function
        name = getattr(step, "__name__", repr(step))
        expected = f"({', '.join(LAW_ARGUMENTS)})"
        if not callable(step):
            raise ArgumentError(f"CompiledLaw step = {self.step!r} is not a function; expected step{expected}")
        try:
            params = list(inspect.signature(step).parameters.values())
        except (TypeError, ValueError):
            return  # a builtin or compiled function without a Python signature: numba checks it
        positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
        required = [p for p in positional if p.default is p.empty]
        extra = [p.name for p in params if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD, p.KEYWORD_ONLY)]
        if extra or len(positional) < len(LAW_ARGUMENTS) or len(required) > len(LAW_ARGUMENTS):
            given = ", ".join(p.name for p in params)
            raise ArgumentError(
                f"CompiledLaw step '{name}' takes ({given}); expected the {len(LAW_ARGUMENTS)} positional arguments "
                f"{expected} (it writes tau and updates state in place)"
            )
        for field in ("state_size", "state_per_joint"):
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ArgumentError(f"CompiledLaw '{name}': {field} = {value!r}; expected an integer >= 0")
        if self.model_point not in tuple(ModelPoint):
            raise ArgumentError(
                f"CompiledLaw '{name}': model_point = {self.model_point!r}; expected one of {[m.name for m in ModelPoint]}"
            )
