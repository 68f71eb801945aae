"""``python -m vgt7sim.cli``."""

import sys

from vgt7sim.cli.app import main

sys.exit(main())
