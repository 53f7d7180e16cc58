"""benchmarks.reproduce: a slice rerun equals its committed runs; a difference is reported by
run and field, and exits 1."""

import json

import pytest

from benchmarks import compare_search, reproduce, results

AGENTS = ["random:seed=3", "tests.agents.search.custom_agent:CentreAgent"]


@pytest.fixture(scope="module")
def committed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("committed")
    assert compare_search.main(["--objects", "cosmetic", "comb", "--seeds", "2",
                                "--agents", *AGENTS, "--out", str(folder)]) == 0
    return folder


def test_a_slice_reproduces_exactly(committed, tmp_path, capsys):
    out = tmp_path / "rerun"
    assert reproduce.main([str(committed), "--objects", "comb", "--seeds", "1..2",
                           "--out", str(out)]) == 0
    report = json.loads((out / "reproduce.json").read_text())
    assert report["compared"] == 2 and report["identical"]
    assert all(v == 0 for v in report["differing"].values())
    assert "2 runs compared" in capsys.readouterr().out


def test_a_difference_is_named_by_run_and_field(committed, tmp_path, capsys):
    payload = json.loads((committed / "results.json").read_text())
    for record in payload["runs"]:  # as if recorded on another machine: resealed, valid
        if record["object"] == "cosmetic" and record["seed"] == 0 and "random" in record["agent"]:
            record["rectangle"][0] += 1.0
            record["success"] = not record["success"]
            record.update(results.sealed(record))
    other = tmp_path / "other"
    other.mkdir()
    (other / "results.json").write_text(json.dumps(payload))
    out = tmp_path / "rerun"
    assert reproduce.main([str(other), "--objects", "cosmetic", "--seeds", "1",
                           "--out", str(out)]) == 1
    report = json.loads((out / "reproduce.json").read_text())
    assert report["differing"]["rectangle"] == 1 and report["differing"]["success"] == 1
    assert report["per_scene"] == {"cosmetic": {"rectangle": 1, "success": 1}}
    assert report["differences"][0]["run"] == ["cosmetic", "random:seed=3", "0"]
    text = capsys.readouterr().out
    assert "cosmetic: 1 rectangle, 1 success" in text and "DIFFERENT" in text


@pytest.mark.parametrize("argv, message", [
    (["--agents", "pyramid-3"], "no runs of agent 'pyramid-3'"),
])
def test_a_slice_outside_the_file_is_refused(committed, tmp_path, capsys, argv, message):
    assert reproduce.main([str(committed), *argv, "--out", str(tmp_path / "o")]) == 2
    assert message in capsys.readouterr().err


def test_a_folder_without_results_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit):
        reproduce.main([str(tmp_path)])
    assert "holds no results.json" in capsys.readouterr().err
