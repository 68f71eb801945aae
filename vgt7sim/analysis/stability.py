"""Stability of the sampled loop before the run: each joint of a controller on a hardware profile as a linear
discrete-time system.

The model (per joint, in acceleration units): computed-force control makes each joint a double integrator
``q'' = a`` (the controller's model is exact to about 1 %); the hardware adds its computation delay (D whole
periods), its drive lag (``tau f' = a - f``), and its velocity estimate (true, the backward difference of the
measured positions, or that difference low-passed); the controller is its own linear model
(``linear_variants()``: CFC's and SCM's ``-Kp q - Kv q-dot`` on the gains' diagonal, ``dob``'s time-delay
estimate and filter, ``dob-hw``'s observer and predictor). The plant is integrated as MuJoCo integrates it, in
the run's sub-steps (:func:`~vgt7sim.control.linear.sub_stepped_plant`): a continuous joint under the hold has no
response at half the control rate, MuJoCo's has a little, and a controller with much gain there diverges on it.
What it leaves out: the encoders' quantization and noise (they do not change stability, only the error floor),
the force limits (a limit bounds a runaway but cannot stabilise it), the coupling between joints and the task's
forces.

For each joint it reports the closed loop's spectral radius (stable below 1), the frequency of its critical mode
(the eigenvalue of largest modulus; the frequency at which an unstable run's oscillation grows), and the gain and
phase margins of the loop broken at the controller's output. :func:`analyze` does it for a
:class:`~vgt7sim.RunSpec`; ``vgt7sim analyze`` prints it, and ``vgt7sim run`` warns before a run it calls
unstable.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from vgt7sim.control.base import HardwareInfo
from vgt7sim.control.linear import LinearJoint, loop_systems, margins, sub_stepped_plant
from vgt7sim.errors import ParameterError
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.params import Params
from vgt7sim.sim.spec import RunSpec, make_controller

#: Spectral radius above which a loop is called unstable (1 + a margin for the eigenvalues' rounding).
UNSTABLE_RADIUS = 1.0 + 1e-9


@dataclass(frozen=True)
class JointLoop:
    """The linear analysis of one joint's loop.

    Attributes:
        joint: the joint (0-5 the legs, 6 the twist).
        variant: which of the controller's linear models (SCM: fixed gains or the largest of its search).
        spectral_radius: the largest modulus of the closed loop's eigenvalues (< 1: stable).
        critical_hz: the frequency of the mode of that eigenvalue [Hz] (0 to half the control rate).
        gain_margin_db: how much the loop gain may grow before instability [dB] (inf: no phase crossover below
            unit gain).
        phase_margin_deg: how much phase lag the loop may take before instability [deg] (inf: no gain crossover).
        crossover_hz: the gain crossover [Hz] (nan: none).
    """

    joint: int
    variant: str
    spectral_radius: float
    critical_hz: float
    gain_margin_db: float
    phase_margin_deg: float
    crossover_hz: float

    @property
    def stable(self) -> bool:
        return self.spectral_radius < UNSTABLE_RADIUS


@dataclass(frozen=True)
class StabilityReport:
    """The analysis of every joint of a run's loop (:func:`analyze`)."""

    controller: str
    hardware: str
    period: float
    joints: tuple[JointLoop, ...]
    note: str = ""

    @property
    def available(self) -> bool:
        """Whether the controller has a linear model (a user's may not)."""
        return bool(self.joints)

    @property
    def worst(self) -> JointLoop | None:
        return max(self.joints, key=lambda j: j.spectral_radius) if self.joints else None

    @property
    def stable(self) -> bool | None:
        return None if not self.joints else all(j.stable for j in self.joints)

    def verdict(self) -> str:
        """One line: stable or not, with the worst joint's figures."""
        w = self.worst
        if w is None:
            return f"{self.controller} on {self.hardware}: no linear model to analyse{self.note}"
        which = f"joint {w.joint}" + (f", {w.variant}" if w.variant else "")
        if self.stable:
            return (f"{self.controller} on {self.hardware}: stable (spectral radius {w.spectral_radius:.4f} at "
                    f"{which}; gain margin {_db(w.gain_margin_db)}, phase margin {_deg(w.phase_margin_deg)}){self.note}")
        return (f"{self.controller} on {self.hardware}: UNSTABLE (spectral radius {w.spectral_radius:.4f} at {which}: "
                f"a mode at {w.critical_hz:.1f} Hz grows by {100 * (w.spectral_radius - 1):.2f} % per period)"
                f"{self.note}")

    def as_dict(self) -> dict:
        return {"controller": self.controller, "hardware": self.hardware, "period_s": self.period,
                "stable": self.stable, "note": self.note, "joints": [asdict(j) for j in self.joints]}


def _db(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.1f} dB"


def _deg(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.1f} deg"


def analyze_joint(ctl: LinearJoint, info: HardwareInfo, joint: int, period: float, variant: str = "",
                  substeps: int = 10) -> JointLoop:
    """The analysis of one joint's loop (:class:`JointLoop`), the plant integrated in ``substeps`` sub-steps."""
    plant = sub_stepped_plant(float(info.lag_time_constant[joint]), period, substeps)
    a_cl, open_loop = loop_systems(ctl, info, joint, period, plant)
    eig = np.linalg.eigvals(a_cl)
    k = int(np.argmax(np.abs(eig)))
    radius = float(abs(eig[k]))
    crit = abs(float(np.angle(eig[k]))) / (2 * math.pi * period)
    gm, pm, fc = margins(open_loop, period)
    return JointLoop(joint=joint, variant=variant, spectral_radius=radius, critical_hz=crit, gain_margin_db=gm,
                     phase_margin_deg=pm, crossover_hz=fc)


def analyze(spec: RunSpec) -> StabilityReport:
    """The linear analysis of the loop of a run: its controller (built as the run builds it, with its options and
    what it knows of its hardware) on its hardware profile, every joint and every linear model the controller
    declares (``linear_variants()``).

    A controller without ``linear_variants`` (a user's own) gets a report with no joints (:attr:`~StabilityReport.
    available` False).
    """
    if not isinstance(spec, RunSpec):
        raise ParameterError(f"analyze() needs a RunSpec, got {spec!r}")
    res = spec.validate()
    model = DynamicsModel(spec.model_params or Params.nominal(), spec.body_set)
    ctl = make_controller(spec, model, np.random.default_rng(0))
    info = res.hardware.info()
    period = spec.settings.control_period
    variants = getattr(ctl, "linear_variants", None)
    if not callable(variants):
        return StabilityReport(res.controller_name, res.hardware.name, period, (),
                               note=" (it declares no linear_variants())")
    joints = []
    for variant, fn in variants().items():
        for j in range(7):
            joints.append(analyze_joint(fn(j), info, j, period, variant, spec.settings.substeps))
    note = ""
    if hasattr(ctl, "kp") and np.count_nonzero(ctl.kp - np.diag(np.diag(ctl.kp))):
        note = " (the gains' off-diagonal terms are left out)"
    if getattr(ctl, "linear_note", ""):
        note += f" ({ctl.linear_note})"
    return StabilityReport(res.controller_name, res.hardware.name, period, tuple(joints), note=note)
