"""``python -m agents.train``: the command of :mod:`agents.learning.train`; with ``--model
dense``, the dense network's (:mod:`agents.train_dense`; its options: ``--model dense
--help``)."""

import sys

from agents.learning.train import main as train_main


def dense_arguments(argv: list[str]) -> list[str] | None:
    """``argv`` without its ``--model dense`` when it asks for the dense network, else None."""
    for k, argument in enumerate(argv):
        if argument == "--model=dense":
            return argv[:k] + argv[k + 1 :]
        if argument == "--model" and argv[k + 1 : k + 2] == ["dense"]:
            return argv[:k] + argv[k + 2 :]
    return None


def main(argv: list[str] | None = None) -> int:
    """Entry point (``pyramid-grasp train`` too); returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    dense = dense_arguments(argv)
    if dense is not None:
        from agents.train_dense import main as dense_main

        return dense_main(dense)
    return train_main(argv)


if __name__ == "__main__":
    sys.exit(main())
