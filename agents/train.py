"""``python -m agents.train``: the command of :mod:`agents.learning.train`."""

import sys

from agents.learning.train import main

if __name__ == "__main__":
    sys.exit(main())
