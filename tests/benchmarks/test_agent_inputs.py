"""A resume refuses runs made from other agent inputs, naming the file: weight files a spec
names, a plug-in's data beside it, its helpers on PYTHONPATH, what ``dependencies()``
declares; what the fingerprint cannot follow is listed in results.json, with a warning."""

import json
import shutil
import textwrap

import pytest

from benchmarks import compare_search
from grasp_env.paths import assets_dir

PLUGIN = '''
import json
import pathlib

import numpy as np
from agents import SearchAgent, SearchResult
{imports}

HERE = pathlib.Path(__file__).parent


class Configured(SearchAgent):
    name = "configured"

    def dependencies(self):
        return {dependencies}

    def search(self, obs):
        width = json.loads((HERE / "conf.json").read_text())["width"]
        return SearchResult(np.array([320, 240, 0, width, 28], np.float32), 0.5, 7, 0.01)
'''


def _plugin(folder, imports="", dependencies="[]"):
    folder.mkdir(exist_ok=True)
    (folder / "configured.py").write_text(PLUGIN.format(imports=imports,
                                                        dependencies=dependencies))
    (folder / "conf.json").write_text(json.dumps({"width": 50}))
    return f"{folder / 'configured.py'}:Configured"


def _run(out, agent, seeds):
    return compare_search.main(["--no-execute", "--objects", "cosmetic", "--seeds", str(seeds),
                                "--agents", agent, "--out", str(out)])


def _refused(capsys, out, agent, fragment):
    before = (out / "results.json").read_text()
    assert _run(out, agent, 2) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("error:") and fragment in err and "changed" in err, err
    assert (out / "results.json").read_text() == before


def test_a_weight_file_named_in_a_spec_is_fingerprinted(tmp_path, capsys):
    weights = tmp_path / "W.pt"
    shutil.copy(assets_dir() / "weights" / "evaluator_small_main.pt", weights)
    agent, out = f"pyramid-3:evaluator={weights}", tmp_path / "out"
    assert _run(out, agent, 1) == 0
    recorded = json.loads((out / "results.json").read_text())["config"]["fingerprint"]
    assert str(weights) in recorded["agents"][agent]
    shutil.copy(assets_dir() / "weights" / "evaluator_paper_main.pt", weights)
    _refused(capsys, out, agent, str(weights))


def test_a_plugins_data_file_beside_it_is_fingerprinted(tmp_path, capsys):
    agent, out = _plugin(tmp_path / "plug"), tmp_path / "out"
    assert _run(out, agent, 1) == 0
    (tmp_path / "plug" / "conf.json").write_text(json.dumps({"width": 70}))
    _refused(capsys, out, agent, "beside/conf.json")


@pytest.mark.slow
def test_a_log_beside_a_plugin_in_the_working_directory_does_not_refuse_a_resume(
    tmp_path, monkeypatch
):
    folder = tmp_path / "work"
    agent, out = _plugin(folder), folder / "out"
    monkeypatch.chdir(folder)
    (folder / "run.log").write_text("first run\n")
    assert _run(out, agent, 1) == 0
    recorded = json.loads((out / "results.json").read_text())["config"]["fingerprint"]
    assert "beside/conf.json" in recorded["agents"][agent]  # named in its source: read
    assert "beside/run.log" not in recorded["agents"][agent]
    (folder / "run.log").write_text("first run\nsecond run\n")
    assert _run(out, agent, 2) == 0
    assert len(json.loads((out / "results.json").read_text())["runs"]) == 2


def test_a_plugins_helper_on_the_python_path_is_fingerprinted(tmp_path, capsys, monkeypatch):
    helpers = tmp_path / "elsewhere"
    helpers.mkdir()
    (helpers / "width_helper_31.py").write_text("WIDTH = 50\n")
    monkeypatch.syspath_prepend(str(helpers))
    agent, out = _plugin(tmp_path / "plug", imports="import width_helper_31"), tmp_path / "out"
    assert _run(out, agent, 1) == 0
    (helpers / "width_helper_31.py").write_text("WIDTH = 70\n")
    _refused(capsys, out, agent, "width_helper_31.py")


def test_files_a_plugin_declares_in_dependencies_are_fingerprinted(tmp_path, capsys):
    data = tmp_path / "plug" / "data"
    data.mkdir(parents=True)
    (data / "table.bin").write_bytes(b"\0" * 16)
    agent = _plugin(tmp_path / "plug", dependencies=f"[{str(data / 'table.bin')!r}]")
    out = tmp_path / "out"
    assert _run(out, agent, 1) == 0
    (data / "table.bin").write_bytes(b"\1" * 16)
    _refused(capsys, out, agent, "table.bin")


def test_imports_the_fingerprint_cannot_follow_are_listed_with_a_warning(tmp_path, capsys):
    imports = textwrap.dedent("""
        try:
            import no_such_helper_module_31
        except ImportError:
            pass
    """)
    agent, out = _plugin(tmp_path / "plug", imports=imports), tmp_path / "out"
    assert _run(out, agent, 1) == 0
    assert "no_such_helper_module_31" in capsys.readouterr().err.split("warning:", 1)[1]
    unfollowed = json.loads((out / "results.json").read_text())["config"]["fingerprint"][
        "unfollowed"]
    assert unfollowed == {agent: ["import no_such_helper_module_31 (no file found)"]}


@pytest.mark.slow
def test_an_unchanged_plugin_resumes(tmp_path):
    agent, out = _plugin(tmp_path / "plug"), tmp_path / "out"
    assert _run(out, agent, 1) == 0
    assert _run(out, agent, 2) == 0
    assert len(json.loads((out / "results.json").read_text())["runs"]) == 2
