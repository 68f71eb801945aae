"""The ``vgt7sim`` console script's entry point, outside the package: importing vgt7sim takes a few seconds (numpy,
scipy, MuJoCo, the compiled kernels), and a Ctrl-C in them must end the command with one line and exit code 130,
as it does once the command runs (:func:`vgt7sim.cli.main`), not with the import's traceback."""

from __future__ import annotations

import sys


def main() -> int:
    try:
        from vgt7sim.cli import main as run
    except KeyboardInterrupt:
        print("vgt7sim: interrupted", file=sys.stderr)
        return 130
    return run()


if __name__ == "__main__":
    sys.exit(main())
