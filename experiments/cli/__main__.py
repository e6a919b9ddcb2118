"""``python -m experiments.cli``: the ``nearlimit`` command."""

import sys

from experiments.cli import main

sys.exit(main())
