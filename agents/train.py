"""``python -m agents.train --model sae|cnn|dense``: train a network. ``sae`` (the default)
and ``cnn`` are :mod:`agents.learning.train`'s; ``dense`` is :mod:`agents.train_dense`'s (its
options: ``--model dense --help``). The same concept has the same flag in all three
(``--data``, ``--out``, ``--report``, ``--epochs``, ``--minutes``, ``--patience``,
``--test-fraction``, ``--seed``, ``--threads``, ``--progress``)."""

import argparse
import sys

MODELS = ("sae", "cnn", "dense")


def split_model(argv: list[str]) -> tuple[str, list[str]]:
    """``(model, the other arguments)``: ``--model`` read by a parser of its own (the
    default ``sae``), so that each model's options are parsed by its own config."""
    selector = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    selector.add_argument("--model", default="sae")
    known, rest = selector.parse_known_args(argv)
    return known.model, rest


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    model, rest = split_model(argv)
    if model == "dense":
        from agents.train_dense import main as dense_main

        return dense_main(rest)
    if model not in MODELS:
        print(f"error: --model must be one of {', '.join(MODELS)}, got {model!r}",
              file=sys.stderr)
        return 2
    from agents.learning.train import main as learning_main

    return learning_main(argv)


if __name__ == "__main__":
    sys.exit(main())
