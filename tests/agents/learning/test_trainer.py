"""The training skeleton the SAE, the CNN and the dense network share: one command
(``python -m agents.train --model sae|cnn|dense``), the same flags, the checks made before
any work (an unwritable ``--out``, too few scenes, numbers named by their flag)."""

import dataclasses

import pytest

from agents.learning.dense_training import DenseTrainConfig
from agents.learning.shards import write_meta, write_shard
from agents.learning.train import TrainConfig
from agents.learning.trainer import MIN_SCENES, check_output, check_scenes
from agents.train import main

from .test_dense_training import write_bar_dataset
from .test_train import synthetic_data

SHARED_FLAGS = ("data", "out", "report", "epochs", "minutes", "patience", "test_fraction",
                "seed", "threads", "progress", "batch_size", "lr", "weight_decay", "colour")


def test_the_models_share_their_flags():
    for config in (TrainConfig, DenseTrainConfig):
        fields = {f.name for f in dataclasses.fields(config)}
        assert set(SHARED_FLAGS) <= fields, config.__name__
        # One time budget, one epoch count: the old per-model names are gone.
        assert not fields & {"minutes_cnn", "time_limit", "epochs_cnn", "epochs_finetune"}


def sae_dataset(directory, scenes):
    data = synthetic_data(scenes, 10, seed=1)
    write_meta(directory, {"generator": "test_trainer"})
    write_shard(directory, 0, data)
    return directory


@pytest.mark.parametrize("model", ["sae", "cnn", "dense"])
def test_an_unwritable_out_is_one_line_before_any_work(model, tmp_path, capsys):
    data = sae_dataset(tmp_path / "data", MIN_SCENES)
    with pytest.raises(SystemExit) as stop:
        main(["--model", model, "--data", str(data), "--out", "/proc/no_such/net.pt",
              "--no-progress"])
    err = capsys.readouterr().err
    assert stop.value.code == 2
    assert "--out /proc/no_such/net.pt: cannot write in /proc" in err
    assert len(err.strip().splitlines()) == 1


def test_check_output_accepts_a_writable_place(tmp_path):
    check_output(tmp_path / "new" / "deeper" / "net.pt", "--out")
    check_output(tmp_path / "report", "--report", directory=True)


def test_too_few_scenes_are_refused_before_training(tmp_path, capsys):
    data = sae_dataset(tmp_path / "data", 4)
    out = tmp_path / "net.pt"
    assert main(["--data", str(data), "--out", str(out), "--no-progress"]) == 2
    assert f"4 scenes; training needs at least {MIN_SCENES}" in capsys.readouterr().err
    assert not out.exists()  # no weights of a held-out AUC from one scene
    write_bar_dataset(tmp_path / "bars", 4, seed=1)
    assert main(["--model", "dense", "--data", str(tmp_path / "bars"), "--out", str(out),
                 "--no-progress"]) == 2
    assert f"4 scenes; training needs at least {MIN_SCENES}" in capsys.readouterr().err
    assert not out.exists()


def test_few_held_out_scenes_warn(capsys):
    check_scenes(40, "data", 0.2)
    assert capsys.readouterr().err == ""
    check_scenes(12, "data", 0.2)
    assert "warning: data: 2 held-out scenes of 12" in capsys.readouterr().err


@pytest.mark.parametrize("flags, message", [
    (["--epochs", "0"], "--epochs must be > 0, got 0"),
    (["--epochs-pretrain", "0"], "--epochs-pretrain must be > 0"),
    (["--lambda-sparse", "-1"], "--lambda-sparse must be >= 0"),
    (["--minutes", "0"], "--minutes must be > 0"),
    (["--model", "cnn", "--batch-size", "0"], "--batch-size must be > 0"),
])
def test_bad_numbers_are_named_by_their_flag(flags, message, tmp_path, capsys):
    data = sae_dataset(tmp_path / "data", MIN_SCENES)
    with pytest.raises(SystemExit) as stop:
        main(["--data", str(data), "--out", str(tmp_path / "net.pt"), *flags])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and message in err and "Config." not in err


def test_an_unknown_model_is_refused(capsys):
    assert main(["--model", "svm"]) == 2
    assert "--model must be one of sae, cnn, dense" in capsys.readouterr().err


def test_the_trainers_and_evaluators_have_no_cycle_even_inside_functions():
    # The cycles issue 33 found (train <-> cnn_training, evaluators.cnn <-> evaluators.sae)
    # ran through imports inside functions, which tests/test_layout.py's check skips.
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]
    files = [p for folder in ("agents/learning", "agents/evaluators")
             for p in (root / folder).glob("*.py") if p.name != "__init__.py"]
    modules = {".".join(p.relative_to(root).with_suffix("").parts): p for p in files}
    graph = {}
    for name, path in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                targets |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
            elif isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
        graph[name] = (targets & set(modules)) - {name}

    def reaches(start, goal, seen=()):
        return any(t == goal or (t not in seen and reaches(t, goal, (*seen, t)))
                   for t in graph[start])

    cycles = [name for name in graph if reaches(name, name)]
    assert not cycles, cycles


def test_every_model_lists_the_shared_flags_in_its_help(capsys):
    for model in ("sae", "cnn", "dense"):
        with pytest.raises(SystemExit):
            main(["--model", model, "--help"])
        text = capsys.readouterr().out
        for flag in ("--data", "--out", "--epochs", "--minutes", "--patience",
                     "--test-fraction", "--seed", "--threads", "--report"):
            assert flag in text, (model, flag)


def test_early_stopping_keeps_the_best_epoch_and_spends_its_patience():
    import time

    import torch

    from agents.learning.trainer import EarlyStopping

    model = torch.nn.Linear(2, 1)
    stopping = EarlyStopping(patience=2)
    for epoch, auc in enumerate([0.6, 0.8, float("nan"), 0.7], start=1):
        with torch.no_grad():
            model.bias.fill_(epoch)
        stopping.update(epoch, auc, model)
        assert stopping.patience_spent == (epoch == 4)
    assert (stopping.best_epoch, stopping.best_auc) == (2, 0.8)
    assert float(stopping.best_state["bias"]) == 2.0  # a copy, not the live weights
    assert not stopping.out_of_time()
    spent = EarlyStopping(patience=1, minutes=1e-6, started=time.perf_counter() - 1)
    assert spent.out_of_time() and spent.stopped_by_time


def test_an_epoch_ends_on_spent_patience_or_time_even_without_validation():
    import time

    import torch

    from agents.learning.trainer import EarlyStopping

    model = torch.nn.Linear(2, 1)
    stopping = EarlyStopping(patience=1)
    assert not stopping.after_epoch(1, 0.7, model) and stopping.best_epoch == 1
    assert stopping.after_epoch(2, 0.6, model) and not stopping.stopped_by_time
    late = time.perf_counter() - 1
    # No validation rows (auc None): nothing recorded, the time budget still ends it.
    blind = EarlyStopping(patience=1, minutes=1e-6, started=late)
    assert blind.after_epoch(1, None, model) and blind.stopped_by_time
    assert blind.best_epoch is None and blind.waited == 0
    assert not EarlyStopping(patience=1).after_epoch(1, None, model)
