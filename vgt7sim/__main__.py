import sys

from vgt7sim.cli import main

sys.exit(main())
