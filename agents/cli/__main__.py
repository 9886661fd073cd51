"""``python -m agents.cli``: the ``two-link-arm`` command."""

import sys

from agents.cli.app import main

if __name__ == "__main__":  # not when a worker process imports it
    sys.exit(main())
