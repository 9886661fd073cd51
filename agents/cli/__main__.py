"""``python -m agents.cli``: the ``two-link-arm`` command."""

import sys

if __name__ == "__main__":  # not when a worker process imports it: it starts light
    from agents.cli import main

    sys.exit(main())
