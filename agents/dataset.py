"""``python -m agents.dataset``: the command of :mod:`agents.learning.dataset`."""

import sys

from agents.learning.dataset import main

if __name__ == "__main__":
    sys.exit(main())
