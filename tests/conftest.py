"""Shared fixtures: the nominal parameters, a seeded random source, random configurations."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import vgt7sim
from vgt7sim import Params
from vgt7sim.errors import AssemblyError
from vgt7sim.kernels import warm_up
from vgt7sim.model.kinematics import passive_joints

# Every process the tests start (the command line, its workers, the docs' snippets) imports the vgt7sim this one
# does. Under ``python -m pytest`` from a clone that is the clone's tree, while a process started elsewhere would
# import the installed copy, whose numba caches are others: in a fresh venv each copy compiled every kernel
# (about a minute of the suite, the first command-line test waiting 50 s on it).
_SOURCE = str(Path(vgt7sim.__file__).resolve().parents[1])
_PATH = os.environ.get("PYTHONPATH", "")
if _SOURCE not in _PATH.split(os.pathsep):
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (_SOURCE, _PATH) if p)


def pytest_configure(config: pytest.Config) -> None:
    """Compile the numba kernels once, in the controlling process, before the xdist workers start: they then
    load them from the cache instead of each compiling them (a no-op when the cache is warm).

    The environments' batch step (:mod:`vgt7sim.sim.envstep`, about 40 s to compile) is left to the tests that
    step an environment: they are one ``xdist_group("envstep")``, so one worker compiles it while the other goes
    on with the rest, instead of both waiting here."""
    if not hasattr(config, "workerinput"):
        from vgt7sim.sim import rollout

        warm_up(background=True)  # the compiled period's kernel in another process, beside the rest (2 cores)
        rollout.wait_compiled()


@pytest.fixture(scope="session")
def params() -> Params:
    return Params.nominal()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def random_configurations(rng: np.random.Generator, params: Params, n: int, *, margin: float = 0.0) -> np.ndarray:
    """``n`` random assemblable configurations within the limits (rejection sampling), shape (n, 7).

    ``margin`` keeps each triangle at least that far [m] from degenerating.
    """
    out = []
    lo, hi = params.lower, params.upper
    while len(out) < n:
        q = rng.uniform(lo, hi)
        try:
            passive_joints(q, params)
        except AssemblyError:
            continue
        if margin > 0:
            try:
                for sign in (-1, 1):
                    qq = q.copy()
                    qq[[2, 5]] += sign * margin
                    passive_joints(qq, params, check=False)
            except AssemblyError:
                continue
        out.append(q)
    return np.array(out)


@pytest.fixture(scope="module")
def configurations() -> np.ndarray:
    """Eight random assemblable configurations within the limits (a fixed seed), shape (8, 7)."""
    return random_configurations(np.random.default_rng(99), Params.nominal(), 8, margin=0.005)


def cli_error(main, argv: list[str], capsys) -> str:
    """Run the CLI in this process and return its one error line, asserting what every bad input must give: exit
    code 2, no traceback, and a single ``vgt7sim:`` line that ends the output."""
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    lines = [x for x in err.strip().splitlines() if x.startswith("vgt7sim:")]
    assert len(lines) == 1 and lines[-1] == err.strip().splitlines()[-1], err
    return lines[0]


def loud_commands(hardware, periods: int = 60, seed: int = 2) -> tuple[np.ndarray, np.ndarray, int]:
    """Case 2 on ``hardware`` driven ``periods`` control periods by random leg forces of up to 280 N (beyond a 200 N
    limit often): the commands (N, 7), the force the plant recorded in each period (N, 7) and the run's sub-steps
    per period (what the identification's applied force is held to)."""
    from vgt7sim import RunSpec
    from vgt7sim.control.base import Action
    from vgt7sim.sim.loop import ClosedLoop
    from vgt7sim.sim.run import plan_run

    spec = RunSpec(case=2, controller="cfc", hardware=hardware, duration=0.08)
    loop = ClosedLoop(spec, plan_run(spec))
    rng = np.random.default_rng(seed)

    class Loud:
        def step(self, obs):
            return Action(force=rng.uniform(-280.0, 280.0, 7) * np.array([1] * 6 + [0.0]))

    commands, applied = [], []
    for _ in range(periods):
        step = loop.advance(Loud())
        commands.append(step.action.force)
        applied.append(step.applied)
    return np.array(commands), np.array(applied), spec.settings.substeps


def assert_same_bits(a, b) -> None:
    """Two runs record the same series, every one equal bit for bit (NaN where NaN)."""
    assert sorted(a.series) == sorted(b.series)
    differ = [k for k in a.series if not np.array_equal(np.asarray(a.series[k]), np.asarray(b.series[k]),
                                                           equal_nan=True)]
    assert not differ, differ
