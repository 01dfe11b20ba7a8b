"""What every planner returns: one :class:`Plan` interface (duration, events, limits, ``sample(dt)``).

A plan is a motion the simulator can follow: ``sample(dt)`` gives the joint reference on a
uniform grid (a :class:`~t3kr_pin.trajectories.JointReference`), ``events`` the payload picks
and releases, ``limits`` what the planner held (named with their units), ``duration`` the
cycle time. Plans that feed a simulation are aligned by default: their picks and releases
fall on the control grid (:data:`CONTROL_PERIOD`), where the simulated plant changes payload.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from t3kr_pin.params import PlantParams

__all__ = ["Plan", "CONTROL_PERIOD"]

#: The control period [s] plans are aligned to unless told otherwise (``PlantParams().control_period``).
CONTROL_PERIOD = PlantParams().control_period


class Plan(ABC):
    """Abstract plan. Subclasses hold ``events`` (a list of :class:`~t3kr_pin.trajectories.cycle.Event`:
    ``kind`` 'pick' / 'release', object ``index``, ``time`` [s], ``mass`` [kg]) and ``time_step`` [s],
    the grid the events lie on (``None``: not aligned)."""

    events: list
    time_step: float | None

    @property
    @abstractmethod
    def duration(self) -> float:
        """Cycle time [s]."""

    @property
    @abstractmethod
    def limits(self) -> dict:
        """Every limit the planner held, by name with its unit (``motor_torque_nm``, ``tcp_jerk_per_axis_m_s3``, ...)."""

    @abstractmethod
    def sample(self, dt: float | None = None):
        """The joint reference sampled every ``dt`` [s] (default: the plan's ``time_step``), events included."""
