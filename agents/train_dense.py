"""``python -m agents.train_dense`` (and ``python -m agents.train --model dense``): train the
dense network (:mod:`agents.learning.dense_training`) on the views the dense agent takes
(:func:`agents.search.dense.frame_area`; learning does not import search, so the command
joins the two)."""

import sys

from agents.learning.dense_training import DenseTrainConfig, train
from agents.search.dense import frame_area
from grasp_env.cli import parse


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    config = parse(DenseTrainConfig, argv)
    try:
        train(config, frame_area)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
