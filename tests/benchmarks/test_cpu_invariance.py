"""benchmarks.cpu_invariance: a scene that differs between emulated host levels is named;
bad levels are refused before anything runs. (The renders themselves: tests/grasp_env/
test_cpu.py.)"""

import pytest

from benchmarks import cpu_invariance


def test_a_differing_level_is_named_by_scene_and_stage():
    same = {"scenes": {"flashlight/0": {"rgb": "a", "depth": "b", "pyramid-3": [[1.0], 2.0]}}}
    other = {"scenes": {"flashlight/0": {"rgb": "c", "depth": "b", "pyramid-3": [[1.0], 2.5]}}}
    assert cpu_invariance.differences({"avx": same, "sse4.1": same}) == []
    assert cpu_invariance.differences({"avx": same, "sse4.1": other}) == [
        "  sse4.1 vs avx, flashlight/0: rgb, pyramid-3 differ"]


@pytest.mark.parametrize("argv, message", [
    (["--levels", "avx", "avx512"], "unknown level 'avx512'"),
    (["--levels", "avx"], "two levels at least"),
    (["--seeds", "0"], "--seeds 0 names no seed"),
    (["--seeds", "0..101"], "at most 100"),
])
def test_bad_arguments_are_refused(argv, message, capsys):
    with pytest.raises(SystemExit):
        cpu_invariance.main(argv)
    assert message in capsys.readouterr().err
