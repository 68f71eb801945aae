"""Every vgt7sim error pickles and crosses a process boundary intact: a worker's error is the same one line in the
parent as in a run without workers."""

from __future__ import annotations

import inspect
import pickle

import pytest

from vgt7sim import errors
from vgt7sim.cli import main
from vgt7sim.studies.execution import run_pool

EXAMPLES = {
    errors.UnknownNameError: (("case", 3, ["1", "2"]), {}),
    errors.JointLimitError: (("s1", 0.35, 0.2, 0.32), {}),
    errors.DivergenceError: (("bad qacc",), {"time": 0.125}),
}


def _all_errors() -> list[type]:
    return [c for _, c in inspect.getmembers(errors, inspect.isclass) if issubclass(c, errors.Vgt7Error)]


def _example(cls: type) -> errors.Vgt7Error:
    args, kwargs = EXAMPLES.get(cls, (("the value 7 is not one of 1, 2",), {}))
    return cls(*args, **kwargs)


def _raise(cls_name: str) -> None:
    raise _example(getattr(errors, cls_name))


@pytest.mark.parametrize("cls", _all_errors(), ids=lambda c: c.__name__)
def test_each_error_round_trips_through_pickle(cls) -> None:
    e = _example(cls)
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is cls and str(back) == str(e) and back.args == e.args
    assert {k: v for k, v in vars(back).items()} == {k: v for k, v in vars(e).items()}


def test_errors_cross_the_pool_intact() -> None:
    names = [c.__name__ for c in _all_errors()]
    assert len(names) >= 15
    for name in ("DivergenceError", "UnknownNameError", "JointLimitError", "TaskError"):
        with pytest.raises(getattr(errors, name)) as info:
            run_pool(_raise, [(name,)], workers=2, on_result=lambda i, r: None)
        assert str(info.value) == str(_example(getattr(errors, name)))
    with pytest.raises(errors.DivergenceError) as info:
        run_pool(_raise, [("DivergenceError",)], workers=1, on_result=lambda i, r: None)
    assert info.value.time == 0.125


NAN_LATER = '''
import numpy as np
from vgt7sim.control.cfc import ComputedForceControl

class NanLater(ComputedForceControl):
    name = "nanlater"
    def step(self, obs):
        a = super().step(obs)
        if obs.t > 0.1:
            a.force[0] = np.nan
        return a
'''


def test_a_divergence_in_the_pool_is_the_same_line_as_without(tmp_path, capsys) -> None:
    f = tmp_path / "nan.py"
    f.write_text(NAN_LATER)
    lines = {}
    for workers in ("1", "2"):
        rc = main(["run", "--case", "2", "--controller", f"{f}:NanLater", "--forces", "--duration", "0.3", "--workers",
                   workers, "--no-figures", "--out", str(tmp_path / f"o{workers}")])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and "Traceback" not in "\n".join(err)
        lines[workers] = err[-1]
    assert lines["1"] == lines["2"]
    assert lines["1"].startswith("vgt7sim: error: simulation diverged at t = 0.100000 s: controller produced non-finite")


def test_a_local_class_that_cannot_reach_a_worker_is_named(tmp_path) -> None:
    from vgt7sim import RunSpec
    from vgt7sim.control.cfc import ComputedForceControl
    from vgt7sim.studies.case_runs import run_all

    class Local(ComputedForceControl):
        name = "local"

    specs = [RunSpec(case=1, controller=Local, duration=0.02), RunSpec(case=1, duration=0.02)]
    with pytest.raises(errors.ParameterError, match=r"the run case1_local cannot be sent to a worker process .*use one "
                                                    r"worker"):
        run_all(specs, tmp_path / "o", figures=False, workers=2)
    assert len(run_all(specs, tmp_path / "o", figures=False, workers=1)) == 2
