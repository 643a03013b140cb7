"""``python -m simulator``: the same as ``rovalloc sim``."""

import sys

from simulator.cli import main

sys.exit(main())
