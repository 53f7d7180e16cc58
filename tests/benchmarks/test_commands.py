"""benchmarks.commands (the ``pyramid-grasp`` console script) and the shared flag vocabulary:
every command's ``--help`` says a shared option (grasp_env.cli.SHARED) the same way."""

import contextlib
import dataclasses
import importlib
import importlib.util
import io
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from benchmarks import commands
from grasp_env import cli

ROOT = Path(__file__).resolve().parents[2]
# Spellings of a shared concept that are not its flag.
NEAR_MISSES = {"--suite": "--suites", "--seed-range": "--seeds", "--output": "--out",
               "--out-dir": "--out", "--n-workers": "--workers", "--num-workers": "--workers"}


def command_configs() -> list[tuple[str, type]]:
    """Every ``(module, config dataclass)`` a command parses with :func:`grasp_env.cli.parse`,
    found in the sources (so that a new command is checked without being listed here)."""
    found = []
    sources = [*ROOT.glob("benchmarks/*.py"), *ROOT.glob("agents/**/*.py"),
               *ROOT.glob("tools/*.py")]
    for path in sorted(sources):
        text = path.read_text()
        if "grasp_env.cli import" not in text:
            continue
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        if name.startswith("tools."):  # scripts, not a package
            spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module  # dataclasses look their module up
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(name)
        for config in dict.fromkeys(re.findall(r"\bparse\((\w+)", text)):
            found.append((name, getattr(module, config)))
    return found


CONFIGS = command_configs()


def help_text(config: type, monkeypatch) -> str:
    """``--help`` of the command parsing ``config``, its whitespace collapsed."""
    monkeypatch.setenv("COLUMNS", "400")  # no wrapping: one line per option
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as stop:
        cli.parse(config, ["--help"])
    assert stop.value.code == 0
    return " ".join(out.getvalue().split())


def test_the_configs_are_found():
    modules = {module for module, _ in CONFIGS}
    for module, _ in commands.COMMANDS.values():  # shims: where their main parses
        target = {"agents.dataset": "agents.learning.dataset",
                  "agents.train": "agents.learning.train"}.get(module, module)
        assert target in modules, module
    assert "benchmarks.scene_digest" in modules and "tools.generated_objects" in modules


@pytest.mark.parametrize("module, config", CONFIGS, ids=[m for m, _ in CONFIGS])
def test_every_shared_option_reads_the_same_in_every_command(module, config, monkeypatch):
    text = help_text(config, monkeypatch)
    fields = {f.name for f in dataclasses.fields(config)}
    for concept, flag in cli.SHARED.items():
        option = f"--{concept}"
        if concept not in fields:
            assert not re.search(rf"{option}\b(?!-)", text), (module, option)
            continue
        assert f"{option} {flag.metavar} {flag.help} (" in text, (
            f"{module}: {option} is not said as grasp_env.cli.SHARED[{concept!r}] says it")
    for wrong, right in NEAR_MISSES.items():
        assert not re.search(rf"{wrong}\b(?!-)", text), f"{module}: {wrong} (use {right})"


@pytest.mark.parametrize("module, config", [
    (m, c) for m, c in CONFIGS if "seeds" in {f.name for f in dataclasses.fields(c)}
    and all(f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
            for f in dataclasses.fields(c))], ids=lambda x: x if isinstance(x, str) else "")
def test_seeds_take_a_count_or_a_range_everywhere(module, config, tmp_path):
    extra = ["--out", str(tmp_path / "digests.json")] if module.endswith("scene_digest") else []
    if module.endswith("backend_scaling"):
        pytest.importorskip("ray")
    assert cli.seed_range(cli.parse(config, ["--seeds", "3", *extra]).seeds) == range(3)
    if module.endswith("backend_scaling"):  # more seeds than workers: its steady state
        assert cli.seed_range(cli.parse(config, ["--seeds", "10..20"]).seeds) == range(10, 20)
        return
    assert cli.seed_range(cli.parse(config, ["--seeds", "4..6", *extra]).seeds) == range(4, 6)


@pytest.mark.parametrize("text, message", [
    ("0", "--seeds 0 names no seed"), ("5..5", "names no seed"), ("3..", "a count N or a range"),
    ("-2", "a count N or a range"), ("0..11", "at most 10 in one command"),
])
def test_a_bad_seeds_value_is_one_line_naming_the_flag(text, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        cli.parse_seeds(text, most=10)


def test_the_console_script_is_the_dispatcher():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["scripts"] == {"pyramid-grasp": "benchmarks.commands:main"}


def test_the_dispatcher_lists_its_commands_and_refuses_others(capsys):
    assert commands.main(["--help"]) == 0
    listing = capsys.readouterr().out
    assert all(name in listing for name in commands.COMMANDS)
    assert commands.main([]) == 2
    assert "usage: pyramid-grasp COMMAND" in capsys.readouterr().err
    assert commands.main(["compre"]) == 2
    assert capsys.readouterr().err.startswith("error: unknown command 'compre'; commands: compare")


@pytest.mark.parametrize("name", list(commands.COMMANDS))
def test_each_command_runs_under_its_name(name, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")
    with pytest.raises(SystemExit) as stop:
        commands.main([name, "--help"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: pyramid-grasp {name} ")
    assert cli.program_name(object) != f"pyramid-grasp {name}"  # reset after the command


def test_a_command_s_refusal_is_its_exit_status(capsys, tmp_path):
    with pytest.raises(SystemExit) as stop:
        commands.main(["scene-digest", "--seeds", "2..1", "--out", str(tmp_path / "d.json")])
    assert stop.value.code == 2
    assert capsys.readouterr().err == "error: --seeds 2..1 names no seed (a count >= 1, or A..B " \
                                      "with A < B)\n"


@pytest.mark.slow  # a subprocess rendering two scenes
def test_the_installed_script_runs_a_command(tmp_path):
    script = Path(sys.executable).parent / "pyramid-grasp"
    if not script.is_file():
        pytest.skip("the project is not installed (./setup.sh installs it)")
    out = tmp_path / "digests.json"
    done = subprocess.run([str(script), "scene-digest", "--objects", "cosmetic", "--seeds", "3..5",
                           "--out", str(out)], capture_output=True, text=True, timeout=600,
                          env={"MUJOCO_GL": "egl", "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr[-2000:]
    import json

    scenes = json.loads(out.read_text())["objects"]["cosmetic"]["scenes"]
    assert {key.split("/")[0] for key in scenes} == {"3", "4"}
