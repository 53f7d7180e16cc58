"""``python -m agents.train_dense``: the command of :mod:`agents.learning.dense_training`."""

import sys

from agents.learning.dense_training import main

if __name__ == "__main__":
    sys.exit(main())
