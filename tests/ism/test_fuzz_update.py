"""Stateful fuzzing of ism.update_scan: valid and invalid scans interleaved on one grid.

After every rule the grid is finite and within its clamps, and the entropy change each accepted
scan reported is the change of the grid's entropy; a refused scan leaves the grid as it was.
Budgets: tests/fuzzing.py (EXACTMAP_FUZZ for a long run).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

import ism
from ism import OccupancyGrid, update_scan
from tests.fuzzing import fuzz_settings

SHAPE, RES = (24, 20), 0.1
SENSORS = {"lidar": ism.lidar(n_rays=12, max_range_m=2.0), "kinect": ism.kinect(n_rays=8)}
READING = st.one_of(
    st.floats(0.0, 6.0),  # returns, the blind zone, beyond z_max
    st.sampled_from([math.inf, math.nan, 0.0]),  # max readings (0.0 is the Kinect's no-return code)
)
# Poses inside, on the edge of and outside the grid, any heading.
POSE = st.tuples(st.floats(-0.5, 2.5), st.floats(-0.5, 2.9), st.floats(-10.0, 10.0))


class UpdateScanMachine(RuleBasedStateMachine):
    """One grid, one sensor and method per run; scans in any order."""

    @initialize(
        sensor=st.sampled_from(sorted(SENSORS)),
        method=st.sampled_from(sorted(ism.METHODS)),
        prior=st.floats(0.01, 0.9),
        outside=st.booleans(),
    )
    def start(self, sensor, method, prior, outside):
        self.sensor = SENSORS[sensor]
        self.method = method
        self.grid = OccupancyGrid(SHAPE, RES, origin_m=(0.0, 0.4), prior=prior, outside_prior=prior if outside else 0.0)
        self.entropy = self.grid.entropy()

    @rule(pose=POSE, readings=st.data())
    def valid_scan(self, pose, readings):
        n = self.sensor.angles().size
        ranges = np.array(readings.draw(st.lists(READING, min_size=n, max_size=n)))
        change = update_scan(self.grid, pose, self.sensor.angles(), ranges, self.sensor, method=self.method)
        assert math.isfinite(change)
        after = self.grid.entropy()
        assert change == pytest.approx(after - self.entropy, rel=1e-9, abs=1e-9)
        self.entropy = after

    @rule(
        kind=st.sampled_from(
            ["negative", "minus_inf", "short", "pose_nan", "pose_2d", "angle_nan", "method", "option"]
        ),
        pose=POSE,
    )
    def invalid_scan(self, kind, pose):
        angles = self.sensor.angles().copy()
        ranges = np.full(angles.size, 1.0)
        method, options = self.method, {}
        if kind == "negative":
            ranges[0] = -0.1
        elif kind == "minus_inf":
            ranges[-1] = -math.inf
        elif kind == "short":
            ranges = ranges[:-1]
        elif kind == "pose_nan":
            pose = (pose[0], math.nan, pose[2])
        elif kind == "pose_2d":
            pose = pose[:2]
        elif kind == "angle_nan":
            angles[0] = math.nan
        elif kind == "method":
            method = "magic"
        else:
            options = {"bogus": 1}
        before = self.grid.copy()
        with pytest.raises((ValueError, TypeError)):
            update_scan(self.grid, pose, angles, ranges, self.sensor, method=method, **options)
        assert self.grid == before

    @rule(row=st.integers(0, SHAPE[0] - 1), col=st.integers(0, SHAPE[1] - 1), bad=st.sampled_from([math.nan, 0.0, 1.0]))
    def a_hand_edited_map_outside_the_clamps_is_refused(self, row, col, bad):
        saved = float(self.grid.prob[row, col])
        self.grid.prob[row, col] = bad
        edited = self.grid.prob.copy()
        with pytest.raises(ValueError):
            update_scan(self.grid, (1.0, 1.5, 0.0), self.sensor.angles(), np.ones(self.sensor.angles().size),
                        self.sensor, method=self.method)  # fmt: skip
        assert np.array_equal(self.grid.prob, edited, equal_nan=True)  # refused before anything was written
        self.grid.prob[row, col] = saved

    @invariant()
    def belief_is_finite_and_clamped(self):
        prob = self.grid.prob
        assert np.isfinite(prob).all()
        assert prob.min() >= self.grid.p_min and prob.max() <= self.grid.p_max


UpdateScanMachine.TestCase.settings = fuzz_settings(max_examples=25, stateful_step_count=20)
TestUpdateScanFuzz = UpdateScanMachine.TestCase
