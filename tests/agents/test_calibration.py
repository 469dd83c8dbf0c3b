"""The final belief's calibration: the counts against brute force, the ECE of a calibrated and of
an overconfident belief, and the report's table and reliability diagram."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.evaluation.calibration import calibration_markdown, expected_calibration_error
from agents.evaluation.report import write_report
from agents.evaluation.runner import evaluate
from agents.rollout import CALIBRATION_BINS, calibration_counts


def test_the_counts_are_brute_forces():
    rng = np.random.default_rng(0)
    prob = rng.choice([0.1, *rng.uniform(0, 1, 20)], size=(30, 40))
    truth, region = rng.random((30, 40)) < prob, rng.random((30, 40)) < 0.6
    counts = calibration_counts(prob, truth, region, 0.1)
    for k, inside in enumerate((True, False)):
        for b in range(CALIBRATION_BINS):
            cells = [(p, t) for p, t, r in zip(prob.ravel(), truth.ravel(), region.ravel(), strict=True)
                     if r == inside and p != 0.1 and min(int(p * 10), 9) == b]  # fmt: skip
            assert counts[k, 0, b] == len(cells)
            assert counts[k, 1, b] == sum(t for _, t in cells)
            assert counts[k, 2, b] == pytest.approx(sum(p for p, _ in cells))


def test_a_calibrated_belief_has_a_small_ece_and_an_overconfident_one_a_large_one():
    rng = np.random.default_rng(1)
    prob = rng.uniform(0.001, 0.999, 200_000)
    region = np.ones(prob.size, dtype=bool)
    calibrated = calibration_counts(prob, rng.random(prob.size) < prob, region, 0.5)
    assert expected_calibration_error(calibrated[0]) < 0.01
    # Believed free at 0.02 where half are occupied (the whiskers' kind): the gap is the ECE.
    whisker = calibration_counts(np.full(1000, 0.02), np.arange(1000) % 2 == 0, np.ones(1000, bool), 0.1)
    assert expected_calibration_error(whisker[0]) == pytest.approx(0.48)
    assert math.isnan(expected_calibration_error(whisker[1]))  # no cell outside: no figure
    assert "| b | 0.4800 | 1,000 | - | 0 |" in calibration_markdown({"b": whisker})


def test_the_report_has_each_agents_ece_and_the_reliability_diagram(tmp_path):
    rows = evaluate(tmp_path, agents=["random", "frontier"], episodes=2, env_kwargs={"max_steps": 40},
                    progress=False, log=None)  # fmt: skip
    write_report(tmp_path, rows, 40)
    text = (tmp_path / "summary.md").read_text()
    assert "**Calibration**" in text and text.index("**Calibration**") < text.index("**Paired")
    assert "| random | 0.0" in text and "| frontier | 0.0" in text
    assert (tmp_path / "reliability.png").is_file()
