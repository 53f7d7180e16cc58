"""grasp_env.cli: a command's options from its config dataclass."""

from dataclasses import dataclass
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
