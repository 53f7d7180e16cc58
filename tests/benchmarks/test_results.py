"""benchmarks.results: one schema for both scene kinds, validated on load; a duplicated,
edited or malformed record is refused by name; the schema's page is current."""

import copy
import json
from pathlib import Path

import pytest

from benchmarks import results

ROOT = Path(__file__).resolve().parents[2]


def single(seed=0, agent="global", **changes):
    record = {"scene": "single", "object": "flashlight", "agent": agent, "seed": seed,
              "seconds": 0.1, "agent_seconds": 0.09, "evaluations": 10, "score": 1.5,
              "success": True, "lift_height": 0.15, "rectangle": [1.0, 2.0, 0.0, 30.0, 20.0],
              "failure": None, "error": None}
    return results.sealed(record | changes)


def clutter(seed=0):
    attempt = {"seconds": 0.1, "agent_seconds": 0.09, "evaluations": 5, "score": 2.0,
               "error": None, "executed": True,
               "success": True, "failure": None, "grasped_object": "comb",
               "rectangle": [1.0, 2.0, 0.0, 30.0, 20.0]}
    return results.sealed({
        "scene": "pile", "agent": "global", "seed": seed, "objects": ["comb", "flashlight"],
        "n_objects": 2, "attempts": [attempt], "executed": 1, "successes": 1, "removed": 1,
        "fallen": 0, "ended": "truncated", "grasp_success_rate": 1.0, "declutter_rate": 0.5})


def payload(runs, scene="single"):
    config = {"protocol_version": "1", "suite": None, "scene": scene, "objects": ["flashlight"],
              "n_objects": None, "agents": ["global"], "seeds": [0, 3], "execute": True,
              "depth_noise": "kinect", "randomize": "none", "robot": "gantry", "hand": {},
              "evaluator": {"main": "paper", "cascade": "paper", "files": {}},
              "fingerprint": {"code": "0" * 64, "objects": {}, "agents": {}},
              "versions": {"python": "3.11.7", "mujoco": "4.2.0"}}
    return {"schema_version": results.SCHEMA_VERSION, "config": config,
            "invocations": [], "runs": runs, "summary": {}}


def test_both_scene_kinds_validate_against_the_one_schema():
    results.validate(payload([single(0), single(1)]))
    results.validate(payload([clutter(0), clutter(1)], scene="pile"))


def _refused(data, *fragments):
    with pytest.raises(ValueError) as error:
        results.validate(data, "out/results.json")
    for fragment in ("out/results.json", *fragments):
        assert fragment in str(error.value), error.value
    return str(error.value)


def test_a_duplicated_record_is_refused_by_name():
    _refused(payload([single(0), single(1), single(0)]),
             "run 2 (global on flashlight, seed 0) repeats run 0")


@pytest.mark.parametrize("field, value", [("success", False), ("seed", 2), ("seconds", 0.2),
                                          ("agent", "pyramid-3")])
def test_an_edited_record_is_refused_by_name(field, value):
    runs = [single(0), single(1)]
    runs[1][field] = value
    _refused(payload(runs), "run 1", "edited")


def test_an_edited_clutter_attempt_is_refused():
    rounds = [clutter(0)]
    rounds[0]["attempts"][0]["success"] = False
    _refused(payload(rounds, "pile"), "run 0 (global on pile, seed 0)", "successes is 1")


@pytest.mark.parametrize("change, message", [
    (lambda r: r.pop("evaluations"), "lacks evaluations"),
    (lambda r: r.update(seconds="0.1"), "seconds: \"0.1\" is not a finite number"),
    (lambda r: r.update(success="yes"), "success: \"yes\" is not true or false"),
    (lambda r: r.update(seed=-1), "seed: -1 is not a seed"),
    (lambda r: r.update(rectangle=[1, 2, 3]), "rectangle"),
    (lambda r: r.update(extra=1), "has unknown extra"),
    (lambda r: r.update(scene="kitchen"), "kitchen"),
])
def test_a_malformed_record_is_refused_by_name(change, message):
    runs = [single(0), single(1)]
    change(runs[1])
    _refused(payload(runs), "run 1", message)


def test_a_file_of_the_old_schema_or_another_kind_is_refused():
    old = payload([single(0)])
    del old["schema_version"]
    _refused(old, f"results schema 1, not {results.SCHEMA_VERSION}")
    _refused(payload([single(0)], scene="pile"), "a single run in a pile file")


def test_load_refuses_non_json_numbers(tmp_path):
    path = tmp_path / "results.json"
    path.write_text(json.dumps(payload([single(0)])).replace("1.5", "NaN"))
    with pytest.raises(ValueError, match="NaN is not a JSON number"):
        results.load(path)


def test_resume_refuses_other_versions_and_changed_inputs():
    old = payload([single(0)])
    old["config"]["fingerprint"]["objects"] = {"/m/cup.obj": "a" * 64}
    new = copy.deepcopy(old["config"])
    assert results.check_resumable(old, new, "f")["fingerprint"]["objects"] == {
        "/m/cup.obj": "a" * 64}
    with pytest.raises(ValueError, match=r"other versions: mujoco 4\.2\.0 \(now 4\.0\.1\)"):
        results.check_resumable(old, new | {"versions": {**new["versions"], "mujoco": "4.0.1"}},
                                "f")
    changed = copy.deepcopy(new)
    changed["fingerprint"]["objects"]["/m/cup.obj"] = "b" * 64
    with pytest.raises(ValueError, match="object '/m/cup.obj' made from other files"):
        results.check_resumable(old, changed, "f")
    more = copy.deepcopy(new)
    more["fingerprint"]["objects"] = {"/m/bowl.obj": "c" * 64}  # another object: merged
    merged = results.check_resumable(old, more, "f")["fingerprint"]["objects"]
    assert set(merged) == {"/m/cup.obj", "/m/bowl.obj"}


def test_the_schema_page_is_current():
    page = ROOT / "docs" / "results_schema.md"
    assert page.read_text() == results.schema_markdown(), (
        "regenerate: python -m benchmarks.results --doc docs/results_schema.md")


def test_the_command_validates_files(tmp_path, capsys):
    good, bad = tmp_path / "good.json", tmp_path / "bad.json"
    good.write_text(json.dumps(payload([single(0)])))
    bad.write_text(json.dumps(payload([single(0), single(0)])))
    assert results.main([str(good)]) == 0
    assert results.main([str(good), str(bad)]) == 1
    captured = capsys.readouterr()
    assert "valid, 1 runs" in captured.out and "repeats run 0" in captured.err



def test_the_writer_writes_what_json_dumps_does_encoding_each_run_once(monkeypatch):
    committed = Path(__file__).resolve().parents[2] / "docs" / "compare_search" / "results.json"
    payload = json.loads(committed.read_text())
    writer = results.ResultsWriter()
    for count in (0, 1, 5, len(payload["runs"])):  # as a command's file grows scene by scene
        grown = payload | {"runs": payload["runs"][:count]}
        assert writer.text(grown) == json.dumps(grown, indent=1)
    assert writer.text(payload) == committed.read_text()  # the committed file's very bytes
    encoded = []
    dumps = json.dumps
    monkeypatch.setattr(json, "dumps", lambda value, **kw: encoded.append(value) or dumps(
        value, **kw))
    writer.text(payload | {"runs": [*payload["runs"], payload["runs"][0]]})
    runs = [v for v in encoded if isinstance(v, dict) and "agent" in v]
    assert runs == [payload["runs"][0]]  # the new run alone, not the 720 again
    assert all(not isinstance(v, dict) or isinstance(v.get("runs", ""), str) for v in encoded)
    with pytest.raises(ValueError, match="shrank"):
        writer.text(payload | {"runs": []})
