"""Round 5's inputs of ``tools/hostile_inputs.py --round 5``: aimed at this round's classes, none named by a
test: users' parts that return the unexpected (types, shapes, values), options at and just past their bounds, and the
analyses (``analyze``, ``analyze --bound``, ``identify``) on hardware they cannot model."""

from __future__ import annotations

from pathlib import Path

S = ["--case", "1", "--duration", "0.02", "--no-figures"]
EX = Path(__file__).resolve().parents[1] / "examples" / "hardware"
PROFILES = Path(__file__).resolve().parents[1] / "vgt7sim" / "hardware" / "profiles"

PARTS = '''
import numpy as np
from vgt7sim import PartInfo
from vgt7sim.hardware import ActuatorStage, LinearJoint, static


class StrSensor:
    def reset(self, rng): pass
    def measure(self, t, q, qd): return ["a"] * 7, qd

class TupleSensor:
    def reset(self, rng): pass
    def measure(self, t, q, qd): return tuple(q), tuple(qd)

class OneValue:
    def reset(self, rng): pass
    def measure(self, t, q, qd): return q

class NoneSensor:
    def reset(self, rng): pass
    def measure(self, t, q, qd): return None, None

class ComplexSensor:
    def reset(self, rng): pass
    def measure(self, t, q, qd): return q + 0j, qd

class IntSensor:
    def reset(self, rng): pass
    def measure(self, t, q, qd): return np.round(q * 1e6).astype(int), qd

class InfLater:
    def reset(self, rng): pass
    def measure(self, t, q, qd): return q, (qd if t < 0.01 else np.full(7, np.inf))

class ScalarStage(ActuatorStage):
    def apply(self, t, command, q, qd): return 1.0

class DictStage(ActuatorStage):
    def apply(self, t, command, q, qd): return {"force": command}

class HugeStage(ActuatorStage):
    def apply(self, t, command, q, qd): return command * 1e300

class NanLinearInfo(PartInfo):
    kind = "nan-linear"
    def linearize(self, period, substeps):
        return tuple(LinearJoint(np.full((1, 1), np.nan), np.zeros((1, 2)), np.zeros((2, 1)), np.eye(2)) for _ in range(7))

class NanLinearSensor:
    def reset(self, rng): pass
    def measure(self, t, q, qd): return q, qd
    def describe(self): return NanLinearInfo()

class WrongShapeInfo(PartInfo):
    kind = "wrong-shape"
    def linearize(self, period, substeps): return (static(1.0),) * 3

class WrongShapeStage(ActuatorStage):
    def describe(self): return WrongShapeInfo()

class DescribeNotInfo(ActuatorStage):
    def describe(self): return {"force_limit": 5}
'''


def _profile(base: str, name: str, old: str | None = None, new: str | None = None, add: str = "") -> str:
    text = (PROFILES / f"{base}.toml").read_text().replace(f'name = "{base}"', f'name = "{name}"')
    if old is not None:
        assert old in text, old
        text = text.replace(old, new)
    return text + add


def _sensor(cls: str) -> str:
    return f'[hardware]\nname = "{cls.lower()}"\n[sensor]\nkind = "parts.py:{cls}"\n'


def _stage(cls: str) -> str:
    return f'[hardware]\nname = "{cls.lower()}"\n[[actuator.stage]]\nkind = "parts.py:{cls}"\n'


FILES = {
    "parts.py": PARTS,
    **{f"se_{c.lower()}.toml": _sensor(c) for c in ("StrSensor", "TupleSensor", "OneValue", "NoneSensor",
                                                   "ComplexSensor", "IntSensor", "InfLater", "NanLinearSensor")},
    **{f"st_{c.lower()}.toml": _stage(c) for c in ("ScalarStage", "DictStage", "HugeStage", "WrongShapeStage",
                                                  "DescribeNotInfo")},
    # options at and just past their bounds
    "lag_1.toml": _profile("industrial", "lag1", "leg_lag_hz = 300.0 ", "leg_lag_hz = 1.0 "),
    "lag_0999.toml": _profile("industrial", "lag0999", "leg_lag_hz = 300.0 ", "leg_lag_hz = 0.999 "),
    "lag_huge.toml": _profile("industrial", "laghuge", "leg_lag_hz = 300.0 ", "leg_lag_hz = 1e9 "),
    "delay_10.toml": _profile("industrial", "delay10", "delay_periods = 1 ", "delay_periods = 10 "),
    "delay_4.toml": _profile("industrial", "delay4", "delay_periods = 1 ", "delay_periods = 4 "),
    "delay_11.toml": _profile("industrial", "delay11", "delay_periods = 1 ", "delay_periods = 11 "),
    "coulomb_199.toml": _profile("industrial-drive", "c199", "leg_coulomb_N = 10.0 ", "leg_coulomb_N = 199.9 "),
    "coulomb_200.toml": _profile("industrial-drive", "c200", "leg_coulomb_N = 10.0 ", "leg_coulomb_N = 200.0 "),
    "screw_max.toml": _profile("industrial-drive", "screwmax", add="leg_screw_stiffness_N_per_um = 1e6\n"),
    "screw_motor.toml": _profile("industrial-drive", "screwmotor", add="leg_screw_stiffness_N_per_um = 2.0\n"
                                 'encoder = "motor"\n'),
    "limit_1.toml": _profile("industrial", "limit1", "leg_force_limit_N = 200.0", "leg_force_limit_N = 1.0"),
    "limit_30.toml": _profile("industrial", "limit30", "leg_force_limit_N = 200.0", "leg_force_limit_N = 30.0"),
    "res_huge.toml": _profile("industrial", "reshuge", "leg_resolution_um = 0.1 ", "leg_resolution_um = 1e4 "),
    "noise_max.toml": _profile("industrial", "noisemax", "leg_noise_um = 0.0 ", "leg_noise_um = 1e4 "),
}


def make_files(base: Path) -> None:
    for name, text in FILES.items():
        (base / name).write_text(text)


def cli_cases(base: Path) -> list[list[str]]:
    b = str(base)
    out = ["--out", f"{b}/out"]
    hw = lambda f: ["run", *S, "--hardware", f"{b}/{f}", *out]  # noqa: E731
    an = lambda f: ["analyze", "--controller", "dob-hw", "--hardware", f"{b}/{f}"]  # noqa: E731
    bd = lambda f: ["analyze", "--bound", "--points", "2", "--hardware", f"{b}/{f}"]  # noqa: E731
    ident = ["identify", "--random-robot", "1", "--candidates", "1", "--duration", "5"]
    sensors = [f"se_{c}.toml" for c in ("strsensor", "tuplesensor", "onevalue", "nonesensor", "complexsensor",
                                        "intsensor", "inflater", "nanlinearsensor")]
    stages = [f"st_{c}.toml" for c in ("scalarstage", "dictstage", "hugestage", "wrongshapestage", "describenotinfo")]
    bounds = ["lag_1.toml", "lag_0999.toml", "lag_huge.toml", "delay_4.toml", "delay_10.toml", "delay_11.toml",
              "coulomb_199.toml", "coulomb_200.toml", "screw_max.toml", "screw_motor.toml", "limit_1.toml", "limit_30.toml",
              "res_huge.toml", "noise_max.toml"]
    return [
        # users' parts that return the unexpected, in a run
        *(hw(f) for f in sensors + stages),
        # options at and past their bounds, in a run and in the bound
        *(hw(f) for f in bounds), *(bd(f) for f in bounds),
        # the analyses on hardware they cannot model
        an("se_nanlinearsensor.toml"), an("st_wrongshapestage.toml"), an("st_describenotinfo.toml"),
        bd("se_nanlinearsensor.toml"), bd("st_wrongshapestage.toml"), bd(f"{EX}/dc_motor.toml"),
        bd(f"{EX}/backlash.toml"), bd("se_onevalue.toml"),
        ["analyze", "--bound", "--points", "2", "--task", "drilling", "--hardware", f"{EX}/backlash.toml"],
        ["analyze", "--bound", "--option", "noise_floor=1e-6", "--hardware", "industrial"],
        [*ident, "--hardware", f"{EX}/dc_motor.toml", "--out", f"{b}/id/a.toml"],
        [*ident, "--hardware", f"{EX}/backlash.toml", "--out", f"{b}/id/b.toml"],
        [*ident, "--hardware", f"{b}/st_scalarstage.toml", "--out", f"{b}/id/c.toml"],
        [*ident, "--hardware", f"{b}/limit_30.toml", "--out", f"{b}/id/d.toml"],
        ["identify", "--duration", "4.99", "--out", f"{b}/id/e.toml"],
        ["identify", "--cutoff", "100.01", "--out", f"{b}/id/f.toml"],
    ]


def api_cases() -> list[str]:
    head = ("import sys, warnings, numpy as np, vgt7sim\nfrom vgt7sim import *\nfrom vgt7sim.hardware import *\n"
            "import vgt7sim.linalg as la\np = Params.nominal()\ntry:\n    {}\nexcept Vgt7Error as e:\n"
            "    print('vgt7sim error:', e, file=sys.stderr); sys.exit(2)\n")
    snippets = [
        # the new linear algebra with what a user might hand it
        "print(la.solve(np.zeros((3, 3)), np.ones(3)))", "print(la.matmul(np.ones((2, 3)), np.ones((2, 3))))",
        "print(la.matmul([[1, 2]], [[1j], [2]]))", "print(la.expm(np.full((2, 2), np.inf)))",
        "print(la.matrix_power(np.eye(2), -1))", "print(la.right_singular(np.full((3, 2), np.nan)))",
        # the bound's and the analysis' inputs near their bounds
        "print(__import__('vgt7sim.analysis.bound').analysis.bound.bound(RunSpec(case=2, forces=True, "
        "hardware='industrial'), points=2001))",
        "print(__import__('vgt7sim.analysis.bound').analysis.bound.bound(RunSpec(case=2, forces=True, "
        "hardware='industrial'), points=2, force_budget=float('inf')).rms_um)",
        "print(__import__('vgt7sim.analysis.bound').analysis.bound.bound(RunSpec(case=2, forces=True, "
        "hardware='industrial'), points=2, force_budget=1e-12).rms_um)",
        "print(ForceLag(0.999))", "print(ForceLag(np.inf))", "print(Drive(encoder='motor'))",
        "print(Drive(encoder='motor', screw_stiffness=[2e6] * 6 + [0]))",
        # the Gymnasium environment fed the unexpected
        "import vgt7sim.gym as g; e = g.TrackEnv(duration=0.01); e.reset(seed=0); print(e.step(np.full(7, 1e300))[4]"
        "['outside_action_space'])",
        "import vgt7sim.gym as g; e = g.TrackEnv(duration=0.01); e.reset(seed=0); print(e.step(np.full(7, -np.inf)))",
        "import vgt7sim.gym as g; e = g.TrackEnv(duration=0.01, render_mode='human')",
        "import vgt7sim.gym as g; e = g.TrackEnv(duration=0.01); e.reset(seed=0); print(e.step([0] * 7)[4]"
        "['episode_index'])",
    ]
    return [head.format(s.replace("\n", "\n    ")) for s in snippets]
