"""Shared fixtures: the default robot, its dumbbell variant and seeded workspace samples."""

import dataclasses

import numpy as np
import pytest

from t3kr_pin import T3KR, T3KRParams


@pytest.fixture(scope="session")
def robot():
    return T3KR.load()


@pytest.fixture(scope="session")
def dumbbell_robot():
    return T3KR.from_params(dataclasses.replace(T3KRParams(), forearm_model="dumbbell"))


def workspace_samples(robot, n, seed):
    """``n`` poses uniformly in the workspace box and random joint rates/accelerations."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.kinematics.workspace_box()
    X = lo + (hi - lo) * rng.random((n, 4))
    q = robot.inverse_kinematics(X)
    qd = rng.uniform(-3.0, 3.0, (n, 4))
    qdd = rng.uniform(-50.0, 50.0, (n, 4))
    return X, q, qd, qdd
