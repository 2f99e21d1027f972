"""The widths objective on an arbitrary sampled reference (a planned cycle, a file's).

The oracle: the paper's cycle given as a sampled Trajectory scores exactly as the same
cycle given by its PickAndPlaceSpec options (the same samples reach the same compiled loop).
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from par4_pino.optimisation.objective import WidthsObjective, default_bounds
from par4_pino.trajectory import PickAndPlaceSpec

SHORT = {"dt": 2e-4}


def test_a_sampled_reference_scores_as_its_spec(robot):
    tr = robot.trajectory(PickAndPlaceSpec(**SHORT))
    by_spec = WidthsObjective(trajectory=SHORT, robot=robot.params)
    by_samples = WidthsObjective(trajectory=tr, robot=robot.params)
    lo, hi = default_bounds()
    X = np.stack([np.full(21, 0.1), lo + (hi - lo) * np.random.default_rng(3).random(21)])
    np.testing.assert_array_equal(by_samples(X), by_spec(X))
    assert by_samples.describe()["trajectory"]["n_samples"] == len(tr)
    # another reference is another objective (a checkpoint of one is refused by the other)
    shorter = robot.trajectory(PickAndPlaceSpec(dt=4e-4))
    other = WidthsObjective(trajectory=shorter, robot=robot.params)
    assert other.fingerprint() != by_samples.fingerprint()
    again = pickle.loads(pickle.dumps(by_samples))
    assert again.fingerprint() == by_samples.fingerprint()
    np.testing.assert_array_equal(again(X[:1]), by_spec(X[:1]))


def test_bad_reference_and_settle_time(robot):
    tr = robot.trajectory(PickAndPlaceSpec(dt=1e-3, duration=0.2))
    with pytest.raises(ValueError, match=r"settle_time must be in \[0, 0.2"):
        WidthsObjective(trajectory=tr, settle_time=0.3, robot=robot.params)
    with pytest.raises(ValueError, match="trajectory must be"):
        WidthsObjective(trajectory=[1, 2, 3], robot=robot.params)
