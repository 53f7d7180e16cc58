"""grasp_env.cli: a command's options from its config dataclass."""

from dataclasses import dataclass, field
from typing import Annotated

import pytest

from grasp_env.cli import names, parse


@dataclass
class Options:
    """A test command."""

    count: int = 1
    """How many."""
    items: Annotated[tuple[str, ...], names("a b")] = ("a", "b")
    """Which."""
    loud: bool = True
    """Say it."""

    def check(self):
        if self.count < 1:
            raise ValueError(f"--count must be >= 1, got {self.count}")


def test_fields_become_options():
    assert parse(Options, []) == Options()
    assert parse(Options, ["--count", "3", "--items", "x", "--no-loud"]) == Options(
        3, ("x",), False)


def test_a_failed_check_is_one_line_and_exit_status_2(capsys):
    with pytest.raises(SystemExit) as stop:
        parse(Options, ["--count", "0"])
    assert stop.value.code == 2
    assert capsys.readouterr().err == "error: --count must be >= 1, got 0\n"


def test_a_malformed_option_exits_2():
    with pytest.raises(SystemExit) as stop:
        parse(Options, ["--count", "many"])
    assert stop.value.code == 2


@dataclass
class Checked:
    """A command whose __post_init__ refuses a value (tyro's own parse error)."""

    count: int = 1

    def __post_init__(self):
        if self.count > 9:
            raise ValueError("count above 9")


def test_the_users_bad_flags_are_one_line(capsys):
    for argv, message in ((["--count", "12"], "count above 9"), (["--out", ""], "--out must")):
        with pytest.raises(SystemExit) as stop:
            parse(Checked, argv)
        assert stop.value.code == 2
        assert message in capsys.readouterr().err


def _a_bug():
    raise ValueError("a bug, not a flag")


@dataclass
class Broken:
    """A command whose default fails: a bug in the command, not the user's flag."""

    items: list = field(default_factory=_a_bug)


def test_a_bug_keeps_its_traceback():
    with pytest.raises(ValueError, match="a bug, not a flag") as raised:
        parse(Broken, [])
    assert any(entry.name == "_a_bug" for entry in raised.traceback)


@pytest.mark.slow
def test_usage_names_the_command_as_the_user_runs_it(tmp_path):
    """``python -m agents.train`` prints that, not the module file's absolute path."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, "-m", "agents.train", "--help"], cwd=root,
                          capture_output=True, text=True, timeout=300)
    assert done.stdout.startswith("usage: python -m agents.train "), done.stdout[:200]
    script = subprocess.run([sys.executable, "benchmarks/search_speed.py", "--help"], cwd=root,
                            capture_output=True, text=True, timeout=300)
    assert script.stdout.startswith("usage: python benchmarks/search_speed.py "), script.stderr


@pytest.mark.parametrize("argv", [["--out", ""], ["--out="], ["--out", "  "]])
def test_an_empty_out_is_refused_not_read_as_the_working_directory(argv, capsys):
    from pathlib import Path

    @dataclass
    class Writes:
        out: Path = Path("results")

    with pytest.raises(SystemExit) as stop:
        parse(Writes, argv)
    assert stop.value.code == 2
    assert capsys.readouterr().err == ("error: --out must name a directory or a file, got an "
                                       "empty string\n")
    assert parse(Writes, ["--out", "."]).out == Path(".")
