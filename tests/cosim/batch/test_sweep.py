"""cosim/batch/sweep.py: a grid's and a Monte Carlo design's samples."""

import numpy as np
import pytest

from sprayer_cosim.cosim.batch.sweep import (
    SweepError,
    grid_samples,
    montecarlo_samples,
    run_seed,
)


def test_grid_product_and_zip():
    rows = grid_samples({"a": [1, 2], "b": [0.1, 0.2, 0.3]})
    assert len(rows) == 6 and rows[0] == {"a": 1, "b": 0.1} and rows[-1] == {"a": 2, "b": 0.3}
    assert grid_samples({"combine": "zip", "a": [1, 2], "b": [5, 6]}) == [{"a": 1, "b": 5}, {"a": 2, "b": 6}]
    with pytest.raises(SweepError, match="lists of one length"):
        grid_samples({"combine": "zip", "a": [1, 2], "b": [5]})
    with pytest.raises(SweepError, match="non-empty list"):
        grid_samples({"a": 3})


def test_montecarlo_same_seed_same_samples_and_distributions_are_honoured():
    design = {
        "samples": 2000,
        "settings": {
            "u": {"dist": "uniform", "low": 2.0, "high": 3.0},
            "n": {"dist": "normal", "mean": 5.0, "std": 0.5},
            "c": {"dist": "choice", "values": [8, 10, 12]},
        },
    }
    a, b = montecarlo_samples(design, 3), montecarlo_samples(design, 3)
    assert a == b
    assert a != montecarlo_samples(design, 4)
    reordered = {"samples": 2000, "settings": dict(reversed(list(design["settings"].items())))}
    assert montecarlo_samples(reordered, 3) == a  # file order does not change the draws
    u = np.array([r["u"] for r in a])
    n = np.array([r["n"] for r in a])
    assert u.min() >= 2.0 and u.max() < 3.0 and abs(u.mean() - 2.5) < 0.03
    assert abs(n.mean() - 5.0) < 0.05 and abs(n.std() - 0.5) < 0.05
    assert {r["c"] for r in a} == {8, 10, 12} and all(isinstance(r["c"], int) for r in a)
    assert run_seed(3, 0) == run_seed(3, 0) != run_seed(3, 1)
