"""benchmarks.reproduce: a slice rerun equals its committed runs; a difference is reported by
run and field, and exits 1."""

import json

import pytest

from benchmarks import compare_search, reproduce, results, scene_digest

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


def resealed(committed, tmp_path, change) -> str:
    """A copy of the committed folder with ``change(record)`` applied to every run, resealed
    (as if recorded on another machine)."""
    payload = json.loads((committed / "results.json").read_text())
    for record in payload["runs"]:
        change(record)
        record.update(results.sealed(record))
    other = tmp_path / "other"
    other.mkdir()
    (other / "results.json").write_text(json.dumps(payload))
    return str(other)


def test_one_tolerance_rule_for_every_float(committed, tmp_path, capsys):
    def noise(record):  # float32 noise on a pixel coordinate: within the rule
        if record["rectangle"]:
            record["rectangle"][0] += 2e-5

    other = resealed(committed, tmp_path, noise)
    assert reproduce.main([other, "--objects", "comb", "--seeds", "1",
                           "--out", str(tmp_path / "a")]) == 0
    assert "identical within 0.0001" in capsys.readouterr().out

    # A score moved by 0.06 is beyond it (the old code said "identical").
    runs = json.loads((committed / "results.json").read_text())["runs"]
    scored = [r | {"score": 15.0} for r in runs]
    report = reproduce.compare(scored, [r | {"score": 15.06} for r in scored])
    assert report["differing"]["score"] == len(runs) and report["verdict"] == "DIFFERENT"
    assert reproduce.compare(scored, [r | {"score": 15.0001} for r in scored])["verdict"] \
        == "identical within 0.0001"
    assert reproduce.compare(scored, [])["verdict"] == "DIFFERENT"  # nothing compared
    assert reproduce.same(1.0, 1.0 + 2e-5) == (True, False)
    assert reproduce.same(300.0, 300.02) == (True, False)  # relative above 1
    assert reproduce.same(0.5, 0.5002) == (False, False)
    assert reproduce.same(3, 3) == (True, True) and reproduce.same(True, False)[0] is False


def test_seeds_the_file_lacks_are_refused_before_running(committed, tmp_path, capsys):
    # The old code reran seeds 2..4, then said "0 compared ... DIFFERENT".
    out = tmp_path / "o"
    assert reproduce.main([str(committed), "--seeds", "5", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds no run of 'random:seed=3' on cosmetic seed 2" in err and "seeds: 0..2" in err
    assert not out.exists()


def test_other_code_is_named_with_its_commit_and_what_changed(committed):
    payload = json.loads((committed / "results.json").read_text())
    payload["config"]["fingerprint"]["code"] = "0" * 64
    payload["invocations"][0]["git_commit"] = "HEAD"
    note = reproduce.code_note(payload)
    assert note.startswith("the committed runs were made by other code or assets (code "
                           "digest 000000000000")
    assert "made at commit HEAD): " in note and "files the runs depend on changed since" in note
    payload["invocations"][0]["git_commit"] = "f" * 40
    assert "which this checkout lacks" in reproduce.code_note(payload)


def test_the_committed_scene_digest_names_the_first_differing_stage(committed, tmp_path,
                                                                     capsys):
    digest = committed / reproduce.DIGEST_FILE
    assert scene_digest.main(["--objects", "comb", "--seeds", "2", "--out", str(digest)]) == 0
    capsys.readouterr()
    assert reproduce.main([str(committed), "--objects", "comb", "--seeds", "1..2",
                           "--out", str(tmp_path / "a")]) == 0
    assert "2 of 2 scenes identical at every stage" in capsys.readouterr().out
    payload = json.loads(digest.read_text())
    payload["objects"]["comb"]["scenes"]["1/none"]["stages"]["rgb"] = "0" * 16
    digest.write_text(json.dumps(payload))
    try:
        assert reproduce.main([str(committed), "--objects", "comb", "--seeds", "1..2",
                               "--out", str(tmp_path / "b")]) == 0  # the runs still agree
        out = capsys.readouterr().out
        assert "1 of 2 scenes identical at every stage" in out
        assert "comb seed 1/none: first differs at rgb" in out
    finally:
        digest.unlink()
