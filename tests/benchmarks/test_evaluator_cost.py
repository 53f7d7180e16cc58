"""benchmarks.evaluator_cost: the quick run, its figures and the plug-in CNN."""

import json
import math

import numpy as np
import pytest

from agents.evaluators import Evaluator, PatchFeatureEvaluator
from agents.perception.spec import FEATURE_DIM
from benchmarks import evaluator_cost


@pytest.mark.slow
def test_quick_run_gives_finite_speedups_ordered_by_evaluations(tmp_path, capsys):
    figure = tmp_path / "cost.png"
    results = evaluator_cost.main(["--quick", "--plot", str(figure)])
    assert set(results) == {"small", "paper", "wide", "patch cnn", "cnn"}
    for name, result in results.items():
        rows = result["agents"]
        assert result["us_per_candidate"] > 0
        assert rows["global"]["speedup"] == rows["global"]["evaluation_ratio"] == 1.0
        for row in rows.values():
            assert math.isfinite(row["speedup"]) and row["speedup"] > 0
            assert 0 < row["network_share"] <= 1
        # The pyramid's layers cut the evaluations; the ceiling follows them.
        fewer = [rows[a]["evaluations"] for a in ("global", "pyramid-2", "pyramid-3")]
        assert fewer == sorted(fewer, reverse=True) and fewer[2] < fewer[0], name
        assert rows["pyramid-3"]["evaluation_ratio"] > rows["pyramid-2"]["evaluation_ratio"] > 1
    # Where the network dominates, the searches' speed follows their evaluations.
    costliest = max(results.values(), key=lambda r: r["us_per_candidate"])["agents"]
    assert costliest["pyramid-3"]["speedup"] > costliest["pyramid-2"]["speedup"] > 1
    out = capsys.readouterr().out
    assert "| cnn |" in out and "| wide |" in out and "x fewer evaluations (ceiling)" in out
    assert figure.stat().st_size > 0
    assert json.loads((tmp_path / "evaluator_cost.json").read_text()).keys() == results.keys()


def test_the_cnn_is_a_seeded_network_on_the_patches():
    features = np.random.default_rng(0).normal(size=(600, FEATURE_DIM)).astype(np.float32)
    cnn = evaluator_cost.PatchCNN(seed=1)
    assert isinstance(PatchFeatureEvaluator(cnn), Evaluator)  # through the adapter
    scores = cnn.score(features)  # more rows than one forward pass takes
    assert scores.shape == (600,) and np.std(scores) > 0
    np.testing.assert_array_equal(evaluator_cost.PatchCNN(seed=1).score(features), scores)
    assert not np.array_equal(evaluator_cost.PatchCNN(seed=2).score(features), scores)


def test_bad_options_are_refused(capsys):
    with pytest.raises(SystemExit) as stop:
        evaluator_cost.main(["--repeats", "0"])
    assert stop.value.code == 2 and "--repeats must be >= 1" in capsys.readouterr().err


def test_the_default_figure_is_no_tracked_file():
    import subprocess
    from pathlib import Path

    plot = evaluator_cost.Config().plot
    assert plot.parts[0] == "results"  # git-ignored
    root = Path(evaluator_cost.__file__).resolve().parents[1]
    tracked = subprocess.run(["git", "ls-files", str(plot), str(plot.with_name(
        "evaluator_cost.json"))], cwd=root, capture_output=True, text=True).stdout
    assert tracked == ""
