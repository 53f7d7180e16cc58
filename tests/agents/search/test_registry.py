import sys
import textwrap

import pytest

from agents.search import (
    ENTRY_POINT_GROUP,
    CascadeSearch,
    GlobalSearch,
    PyramidSearch,
    RandomAgent,
    SearchAgent,
    available,
    make,
)

from .synthetic import BumpEvaluator

PLUGIN = textwrap.dedent(
    """
    import numpy as np
    from agents.search.base import SearchAgent, SearchResult

    class CornerAgent(SearchAgent):
        name = "corner"

        def __init__(self, width=50.0):
            self.width = width

        def search(self, obs):
            rect = np.array([0, 0, 0, self.width, 30], np.float32)
            return SearchResult(rect, 0.0, 0, 0.0, [])

    class NotAnAgent:
        pass
    """
)


@pytest.fixture
def plugin_module(tmp_path, monkeypatch):
    """A module ``search_plugin_agents`` importable from a temporary directory."""
    (tmp_path / "search_plugin_agents.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    sys.modules.pop("search_plugin_agents", None)


def test_builtin_names():
    bump = BumpEvaluator([0, 0, 0, 50, 30])
    assert isinstance(make("global", evaluator=bump), GlobalSearch)
    assert isinstance(make("cascade", evaluator=bump, coarse_evaluator=bump), CascadeSearch)
    assert isinstance(make("random", seed=3), RandomAgent)
    three = make("pyramid", evaluator=bump)
    assert isinstance(three, PyramidSearch) and three.layers == 3 and three.name == "pyramid-3"
    assert make("pyramid", layers=2, evaluator=bump).layers == 2
    assert make("pyramid-2", evaluator=bump).layers == 2
    assert {"global", "cascade", "pyramid", "random"} <= set(available())


def test_make_takes_every_spec_the_commands_take(plugin_module):
    from benchmarks.agent_specs import build_agents

    agent = make("pyramid-3:evaluator=small")
    assert isinstance(agent, PyramidSearch) and agent.layers == 3
    assert agent.scorer.size == "small"
    assert make("pyramid:layers=2,window=2").window == 2
    assert make("search_plugin_agents:CornerAgent:width=70").act({})[3] == 70.0
    cnn = make("pyramid-3:evaluator=cnn")
    assert cnn.scorer.size == "cnn"
    # The same spec through a command's parser builds the same agent.
    built = build_agents(["pyramid-3:evaluator=cnn"])["pyramid-3:evaluator=cnn"]
    assert (type(built), built.layers, built.scorer.size) == (PyramidSearch, 3, "cnn")
    with pytest.raises(ValueError, match="evaluator given both in the spec and as keyword"):
        make("pyramid-3:evaluator=cnn", evaluator="small")


def test_module_class_string(plugin_module):
    agent = make("search_plugin_agents:CornerAgent", width=70.0)
    assert isinstance(agent, SearchAgent) and agent.act({})[3] == 70.0


def test_entry_point_plugin(plugin_module):
    dist = plugin_module / "search_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: search-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\ncorner = search_plugin_agents:CornerAgent\n"
        "broken = search_plugin_agents:NotAnAgent\n"
    )
    assert {"corner", "broken"} <= set(available())
    assert make("corner").act({})[3] == 50.0
    with pytest.raises(ValueError, match="not a SearchAgent"):
        make("broken")


def test_unknown_name_lists_the_available_agents():
    with pytest.raises(ValueError, match="available: .*global.*pyramid"):
        make("exhaustive")


@pytest.mark.parametrize(
    "spec, match",
    [("no_such_module_xyz:Agent", "cannot import"), ("agents.search:NoSuchAgent", "no attribute"),
     ("search_plugin_agents:NotAnAgent", "not a SearchAgent"), (":Agent", "module:Class")],
)
def test_bad_import_strings_raise(plugin_module, spec, match):
    with pytest.raises(ValueError, match=match):
        make(spec)


def test_bad_configuration_through_make():
    bump = BumpEvaluator([0, 0, 0, 50, 30])
    with pytest.raises(ValueError, match="layers"):
        make("pyramid", layers=0, evaluator=bump)
    with pytest.raises(ValueError, match="alpha"):
        make("global", alpha=0, evaluator=bump)
    with pytest.raises(ValueError, match="already fixes"):
        make("pyramid-2", layers=3, evaluator=bump)
    with pytest.raises(ValueError, match="agent name"):
        make(None)


def test_impossible_pyramids_and_unknown_arguments_fail_when_made():
    with pytest.raises(ValueError, match="at most 4 layers"):
        make("pyramid-20")
    with pytest.raises(ValueError, match="at most"):
        make("pyramid", layers=6)
    with pytest.raises(ValueError, match="'global' does not take.*colour"):
        make("global", colour="red")
    with pytest.raises(ValueError, match="does not take.*windw"):
        make("pyramid-3", windw=2)


def _hidden(scorer):
    return scorer.load().evaluator.hidden


def test_make_takes_an_evaluator_size_or_weight_file(tmp_path):
    from agents.evaluators.sae import load_default

    assert _hidden(make("global").scorer) == (200, 200)  # the paper's size by default
    assert _hidden(make("pyramid-3", evaluator="small").scorer) == (64, 32)
    cascade = make("cascade", evaluator="small")
    assert (_hidden(cascade.scorer), _hidden(cascade.coarse_scorer)) == ((64, 32), (16, 8))
    cascade = make("cascade", evaluator="paper", coarse_evaluator="small")
    assert (_hidden(cascade.scorer), _hidden(cascade.coarse_scorer)) == ((200, 200), (16, 8))
    path = load_default("main", "small").save(tmp_path / "mine.pt")
    for given in (path, str(path)):
        cascade = make("cascade", evaluator=given)
        assert cascade.scorer.evaluator.hidden == (64, 32)  # loaded at once, from the file
        assert _hidden(cascade.coarse_scorer) == (50, 50)  # the default size's first stage


@pytest.mark.parametrize("value, message", [
    ("huge", "huge: neither a shipped evaluator"),
    ("/no/such/weights.pt", "weights.pt: neither a shipped evaluator"),
    (3, "has no score_rectangles"),
])
def test_a_bad_evaluator_is_a_clear_value_error(value, message):
    with pytest.raises(ValueError, match=message):
        make("pyramid-3", evaluator=value)


def test_evaluator_options_of_the_command_lines():
    from agents.search.registry import evaluator_choices, evaluator_kwargs

    assert evaluator_choices(None) == {"main": "paper", "cascade": "paper"}
    assert evaluator_choices("small") == {"main": "small", "cascade": "small"}
    assert evaluator_choices("w.pt") == {"main": "w.pt", "cascade": "paper"}
    assert evaluator_choices("main=w.pt,cascade=small") == {"main": "w.pt", "cascade": "small"}
    assert evaluator_choices("cascade=c.pt") == {"main": "paper", "cascade": "c.pt"}
    for bad in ("", "main=", "main=a,main=b", "first=small"):
        with pytest.raises(ValueError, match="--evaluator"):
            evaluator_choices(bad)
    assert evaluator_kwargs("pyramid-2", "small") == {"evaluator": "small"}
    assert evaluator_kwargs("cascade", "w.pt") == {"evaluator": "w.pt",
                                                   "coarse_evaluator": "paper"}
    assert evaluator_kwargs("random", "small") == {}  # agents without an evaluator


RUNNER = textwrap.dedent(
    """
    import sys
    from agents.search.registry import resolve
    print(resolve(sys.argv[1]).__name__)
    """
)


def _resolve_from(cwd, spec, runner_dir):
    """Resolve ``spec`` in a fresh interpreter running a script of ``runner_dir`` from ``cwd``
    (so the script's folder, not the cwd, is on sys.path: as with
    ``python benchmarks/compare_search.py``)."""
    import subprocess

    runner_dir.mkdir(parents=True, exist_ok=True)
    (runner_dir / "runner.py").write_text(RUNNER)
    return subprocess.run([sys.executable, str(runner_dir / "runner.py"), spec], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_a_plugin_module_in_the_working_directory_resolves(tmp_path):
    (tmp_path / "my_agent.py").write_text(PLUGIN)
    done = _resolve_from(tmp_path, "my_agent:CornerAgent", tmp_path / "scripts")
    assert done.stdout.strip() == "CornerAgent", done.stderr


@pytest.mark.slow
def test_the_readme_plugin_resolves_from_the_repository_root(tmp_path):
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]
    done = _resolve_from(root, "tests.agents.search.custom_agent:CentreAgent", tmp_path / "s")
    assert done.stdout.strip() == "CentreAgent", done.stderr


@pytest.mark.slow
def test_a_plugin_file_path_resolves(tmp_path):
    (tmp_path / "plugins").mkdir()
    (tmp_path / "plugins" / "corner.py").write_text(PLUGIN)
    for spec in (f"{tmp_path}/plugins/corner.py:CornerAgent", "plugins/corner.py:CornerAgent"):
        done = _resolve_from(tmp_path, spec, tmp_path / "scripts")
        assert done.stdout.strip() == "CornerAgent", done.stderr
    agent = make(f"{tmp_path}/plugins/corner.py:CornerAgent", width=40.0)
    assert agent.width == 40.0


@pytest.mark.parametrize("spec, message", [
    ("no_such_module_xyz:Agent", "cannot import module 'no_such_module_xyz'"),
    ("missing/file.py:Agent", "is not a Python file"),
])
def test_unresolvable_plugins_name_what_is_missing(spec, message):
    with pytest.raises(ValueError, match=message):
        make(spec)


NO_INIT = textwrap.dedent(
    """
    import numpy as np
    from agents.search.base import SearchAgent, SearchResult

    class BareAgent(SearchAgent):
        def search(self, obs):
            return SearchResult(np.array([0, 0, 0, 50, 30], np.float32), 0.0, 0, 0.0, [])

    class NeedsWidth(BareAgent):
        def __init__(self, width):
            self.width = width
    """
)


@pytest.fixture
def module_dir(tmp_path, monkeypatch):
    """A temporary folder on sys.path; the modules written there are forgotten after."""
    monkeypatch.syspath_prepend(str(tmp_path))
    before = set(sys.modules)
    yield tmp_path
    for name in set(sys.modules) - before:
        if name.startswith(("plugin_", "pyramid_grasp_plugin_")):
            del sys.modules[name]


@pytest.mark.parametrize("form", ["module", "file"])
@pytest.mark.parametrize("cls, kwargs, message", [
    ("BareAgent", {"width": 3}, "does not take these arguments.*width.*no arguments"),
    ("NeedsWidth", {}, "does not take these arguments.*missing.*width.*it takes: width"),
    ("NeedsWidth", {"width": 3, "colour": 1}, "does not take.*colour"),
])
def test_arguments_a_plugin_class_does_not_take_are_one_line(module_dir, form, cls, kwargs,
                                                             message):
    (module_dir / "plugin_bare.py").write_text(NO_INIT)
    spec = ("plugin_bare" if form == "module" else str(module_dir / "plugin_bare.py"))
    with pytest.raises(ValueError, match=message) as caught:
        make(f"{spec}:{cls}", **kwargs)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("form", ["module", "file"])
@pytest.mark.parametrize("source, message", [
    ("def broken(:\n", "fails to import: SyntaxError"),
    ("raise RuntimeError('no licence')\n", "fails to import: RuntimeError: no licence"),
])
def test_a_plugin_that_fails_to_import_is_one_line(module_dir, form, source, message):
    (module_dir / "plugin_broken.py").write_text(source)
    spec = ("plugin_broken" if form == "module" else str(module_dir / "plugin_broken.py"))
    with pytest.raises(ValueError, match=message) as caught:
        make(f"{spec}:Agent")
    assert "\n" not in str(caught.value)


def test_a_plugin_file_imports_its_sibling_modules(tmp_path):
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    (plugins / "plugin_widths.py").write_text("WIDTH = 61.0\n")
    (plugins / "plugin_lazy.py").write_text("HEIGHT = 33.0\n")
    (plugins / "sibling_agent.py").write_text(textwrap.dedent(
        """
        import numpy as np
        from agents.search.base import SearchAgent, SearchResult
        from plugin_widths import WIDTH

        class CornerAgent(SearchAgent):
            def search(self, obs):
                from plugin_lazy import HEIGHT  # imported later, inside search

                rect = np.array([0, 0, 0, WIDTH, HEIGHT], np.float32)
                return SearchResult(rect, 0.0, 0, 0.0, [])
        """
    ))
    runner = textwrap.dedent(
        """
        import sys
        from agents.search import make
        print(make(sys.argv[1]).act({}).tolist())
        """
    )
    (tmp_path / "runner.py").write_text(runner)
    import subprocess

    done = subprocess.run([sys.executable, str(tmp_path / "runner.py"),
                           f"{plugins / 'sibling_agent.py'}:CornerAgent"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.stdout.strip() == "[0.0, 0.0, 0.0, 61.0, 33.0]", done.stderr
