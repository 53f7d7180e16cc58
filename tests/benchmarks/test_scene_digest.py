"""benchmarks.scene_digest: the same machine gives the same digests; a changed stage is named
first, a changed image is placed."""

import json

import numpy as np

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
    assert scene_digest.main(["--compare", str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert "cosmetic: the loader differs first at visual 0 texture" in out
    assert "first differs at rgb (1 of 1200 16-px blocks, largest block-sum change 2)" in out
