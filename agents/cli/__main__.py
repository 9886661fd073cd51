"""``python -m agents.cli``: the ``two-link-arm`` command."""

import sys

from agents.cli.app import main

sys.exit(main())
