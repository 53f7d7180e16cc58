"""benchmarks.scene_digest: the same machine gives the same digests; a changed stage is named
first, a changed image is placed."""

import json

import numpy as np
import pytest

from benchmarks import scene_digest


def test_digests_repeat_and_a_difference_is_named(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    argv = ["--objects", "cosmetic", "--seeds", "1"]
    assert scene_digest.main([*argv, "--out", str(a)]) == 0
    assert scene_digest.main([*argv, "--out", str(b)]) == 0
    assert a.read_text() == b.read_text()
    capsys.readouterr()
    assert scene_digest.main(["--compare", str(a), str(b)]) == 0
    assert "cosmetic seed 0/none: identical" in capsys.readouterr().out
    other = json.loads(b.read_text())
    scene = other["objects"]["cosmetic"]["scenes"]["0/none"]
    scene["stages"]["rgb"] = "0" * 16
    blocks = np.array(scene["rgb_blocks"])
    blocks[3, 4, 0] += 2.0
    scene["rgb_blocks"] = blocks.tolist()
    other["objects"]["cosmetic"]["object"]["visual 0 texture"] = "f" * 16
    b.write_text(json.dumps(other))
    assert scene_digest.main(["--compare", str(a), str(b)]) == 1
    out = capsys.readouterr().out
    assert "cosmetic: the loader differs first at visual 0 texture" in out
    assert "first differs at rgb (1 of 1200 16-px blocks, largest block-sum change 2)" in out
    assert "flags, pinned) vs " in out  # the CPU and whether the renderer was pinned


def test_unusable_files_give_one_line(tmp_path, capsys):
    digest = {"format": 2, "versions": {}, "cpu": None,
              "objects": {"comb": {"object": {"hulls": "a"}, "scenes": {"0/none": {
                  "stages": {"rgb": "b"}}}}}}
    good, other = tmp_path / "good.json", tmp_path / "other.json"
    good.write_text(json.dumps(digest))
    other.write_text(json.dumps(digest | {"objects": {"shovel": digest["objects"]["comb"]}}))
    (tmp_path / "empty.json").write_text("")
    (tmp_path / "foreign.json").write_text(json.dumps({"runs": []}))
    for name, message in [("missing.json", "no such digest file"),
                          ("empty.json", "not a scene digest file (unreadable JSON"),
                          ("foreign.json", "not a scene digest file (python -m"),
                          ("other.json", "no object and seed in common (objects comb vs "
                                         "shovel)")]:
        assert scene_digest.main(["--compare", str(good), str(tmp_path / name)]) == 2
        captured = capsys.readouterr()
        assert captured.out == "" and message in captured.err
        assert len(captured.err.strip().splitlines()) == 1
    with pytest.raises(SystemExit):
        scene_digest.main(["--out", str(tmp_path)])
    assert f"--out {tmp_path} is a directory" in capsys.readouterr().err
