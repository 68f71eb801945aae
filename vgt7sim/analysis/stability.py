"""Stability of the sampled loop before the run: each joint of a controller on a hardware profile as a linear
discrete-time system.

The model (per joint, in acceleration units): computed-force control makes each joint a double integrator
``q'' = a`` (the controller's model is exact to about 1 %); the hardware adds its computation delay (D whole
periods), its drive lag (``tau f' = a - f``), and its velocity estimate (true, the backward difference of the
measured positions, or that difference low-passed); the controller is its own linear model
(``linear_variants()``: CFC's and SCM's ``-Kp q - Kv q-dot`` on the gains' diagonal, ``dob``'s time-delay
estimate and filter, ``dob-hw``'s observer and predictor). The plant is integrated as MuJoCo integrates it, in
the run's sub-steps, the loop composed from the hardware parts' own linear models
(:func:`~vgt7sim.lti.compose_loop`): a continuous joint under the hold has no response at half the
control rate, MuJoCo's has a little, and a controller with much gain there diverges on it.
What it leaves out: the encoders' quantization and noise (they do not change stability, only the error floor),
the force limits (a limit bounds a runaway but cannot stabilise it), the coupling between joints and the task's
forces.

For each joint it reports the closed loop's spectral radius (stable below 1), the frequency of its critical mode
(the eigenvalue of largest modulus; the frequency at which an unstable run's oscillation grows), and the gain and
phase margins of the loop broken at the controller's output. Then the seven joints together
(:func:`coupled_loop`): the legs' viscous friction couples them, in the plant (``M^-1 C_f``) and in every
controller's force, which compensates it at the velocity the controller uses, when the force acts; under a delay
that compensation is stale. The coupled loop's spectral radius decides stable or not (``docs/results/hardware.md``:
where the joints alone and the coupled loop disagree, and which the runs side with). :func:`analyze` does it for a
:class:`~vgt7sim.RunSpec`; ``vgt7sim analyze`` prints it, and ``vgt7sim run`` warns before a run it calls
unstable.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from vgt7sim.control.base import HardwareInfo
from vgt7sim.errors import ParameterError
from vgt7sim.lti import CONVENTION_MS, LinearJoint, compose_loop, hardware_model, loop_systems, margins, peak_sensitivity
from vgt7sim.params import Params
from vgt7sim.sim.spec import RunSpec, controller_model, make_controller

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
        peak_sensitivity: the peak of ``|1 / (1 + L)|`` (the motion-control convention asks at most 2:
            :data:`~vgt7sim.lti.CONVENTION_MS`).
    """

    joint: int
    variant: str
    spectral_radius: float
    critical_hz: float
    gain_margin_db: float
    phase_margin_deg: float
    crossover_hz: float
    peak_sensitivity: float = math.nan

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
    #: variant -> (spectral radius, critical mode [Hz]) of the seven joints' loop coupled through the friction
    coupled: dict = field(default_factory=dict)

    @property
    def available(self) -> bool:
        """Whether the controller has a linear model (a user's may not)."""
        return bool(self.joints)

    @property
    def worst(self) -> JointLoop | None:
        return max(self.joints, key=lambda j: j.spectral_radius) if self.joints else None

    @property
    def critical(self) -> tuple[float, float, str] | None:
        """``(spectral radius, critical mode [Hz], variant)`` of the coupled loop of the worst variant (the joints
        alone where there is no coupled loop)."""
        if self.coupled:
            variant = max(self.coupled, key=lambda k: self.coupled[k][0])
            return (*self.coupled[variant], variant)
        w = self.worst
        return None if w is None else (w.spectral_radius, w.critical_hz, w.variant)

    @property
    def gain_margin_db(self) -> float:
        """The least gain margin of its joints' loops [dB] (nan: not analysed)."""
        return min((j.gain_margin_db for j in self.joints), default=math.nan)

    @property
    def phase_margin_deg(self) -> float:
        """The least phase margin of its joints' loops [deg] (nan: not analysed)."""
        return min((j.phase_margin_deg for j in self.joints), default=math.nan)

    @property
    def peak_sensitivity(self) -> float:
        """The largest peak sensitivity of its joints' loops (nan: not analysed)."""
        return max((j.peak_sensitivity for j in self.joints), default=math.nan)

    @property
    def meets_convention(self) -> bool | None:
        """Whether every joint's loop keeps the motion-control convention (peak sensitivity at most 2: gain margin
        6 dB, phase margin 29 deg) and the loop is stable (None: not analysed)."""
        if not self.joints:
            return None
        return bool(self.stable) and self.peak_sensitivity <= CONVENTION_MS

    @property
    def stable(self) -> bool | None:
        """Whether every loop is stable: the seven joints coupled through the friction (the joints alone when the
        coupled loop was not built)."""
        if not self.joints:
            return None
        if self.coupled:
            return all(rho < UNSTABLE_RADIUS for rho, _ in self.coupled.values())
        return all(j.stable for j in self.joints)

    def verdict(self) -> str:
        """One line: stable or not, with the worst joint's figures."""
        w = self.worst
        if w is None:
            return f"{self.controller} on {self.hardware}: not analysed{self.note}"
        rho, hz, variant = self.critical
        which = f", {variant}" if variant else ""
        gm, pm = self.gain_margin_db, self.phase_margin_deg
        if self.stable:
            return (f"{self.controller} on {self.hardware}: stable (spectral radius {rho:.4f}{which}, the joints "
                    f"coupled; alone, the least margins {_db(gm)} and {_deg(pm)}){self.note}")
        return (f"{self.controller} on {self.hardware}: UNSTABLE (spectral radius {rho:.6g}{which}: a mode at "
                f"{hz:.1f} Hz grows by {100 * (rho - 1):.3g} % per period){self.note}")

    def as_dict(self) -> dict:
        return {"controller": self.controller, "hardware": self.hardware, "period_s": self.period,
                "stable": self.stable, "note": self.note, "joints": [asdict(j) for j in self.joints],
                "coupled": {k: {"spectral_radius": r, "critical_hz": f} for k, (r, f) in self.coupled.items()}}


def _db(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.1f} dB"


def _deg(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.1f} deg"


def plant_against_model(spec: RunSpec, model) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    """``(gain, friction, compensation)`` of the coupled loop at the home configuration, in acceleration units.

    The controller's force ``M_model a + C_f,model v_used`` moves the plant as ``M_plant^-1 (F - C_f,plant v)``:
    ``gain = M_plant^-1 M_model`` (None when the plant's drive inertia is the one the model believes: the rigid
    model is taken as exact, as under computed-force control), ``friction = M_plant^-1 C_f,plant`` and
    ``compensation = M_model^-1 C_f,model``. ``M_plant`` is the model's rigid M with the plant's drive inertia in
    place of the believed; ``C_f`` the legs' viscous friction plus the drives'.
    """
    plant_params = spec.plant_params or Params.nominal()
    model_params = spec.model_params or Params.nominal()
    m_model = model.terms(model_params.q_home, np.zeros(7), check=False).mass_matrix
    drive = spec.resolved.hardware.info().transmission
    true_m = np.zeros(7) if drive is None else np.asarray(drive.reflected_inertia)
    true_b = np.zeros(7) if drive is None else np.asarray(drive.viscous)
    believed_m = np.zeros(7) if model.drive is None else model.drive.inertia
    believed_b = np.zeros(7) if model.drive is None else model.drive.viscous
    same = np.array_equal(true_m, believed_m)
    m_plant = m_model if same else m_model + np.diag(true_m - believed_m)
    inv_plant, inv_model = np.linalg.inv(m_plant), np.linalg.inv(m_model)
    friction = inv_plant @ np.diag(plant_params.joint_viscous + true_b)
    compensation = inv_model @ np.diag(model_params.joint_viscous + believed_b)
    return (None if same else inv_plant @ m_model), friction, compensation


def screw_note(drive, model, params: Params, period: float) -> str:
    """The screws' resonance, which the loop's model leaves out: the two-mass mode ``sqrt(k (1 / m + 1 / M_jj)) / 2
    pi`` of each compliant leg (``m`` its drive's inertia on the nut's side, ``M_jj`` the rigid mechanism's at home),
    the lowest of them ('' without a compliant screw)."""
    if drive is None or not any(drive.screw_stiffness):
        return ""
    rigid = np.diag(model.terms(params.q_home, np.zeros(7), check=False).mass_matrix)
    if model.drive is not None:
        rigid = rigid - model.drive.inertia
    k, m = np.asarray(drive.screw_stiffness), np.asarray(drive.reflected_inertia)
    on = k > 0
    f = np.sqrt(k[on] * (1.0 / np.maximum(m[on], 1e-3) + 1.0 / rigid[on])) / (2 * math.pi)
    return (f" (the screws' resonance, {f.min():.0f} Hz at its lowest, is not in the loop's model: above the control "
            f"rate's half it aliases)" if f.min() > 0.5 / period else f" (the screws' resonance, {f.min():.0f} Hz at "
            "its lowest, is not in the loop's model)")


def coupled_loop(controllers: list[LinearJoint], velocity_used: list[tuple[np.ndarray, np.ndarray]],
                 info: HardwareInfo, period: float, substeps: int, friction: np.ndarray,
                 compensation: np.ndarray, gain: np.ndarray | None = None) -> np.ndarray:
    """The closed loop of all seven joints at once, coupled through the legs' viscous friction: the state matrix.

    Each joint's controller is ``controllers[j]`` (input its measured ``[q, q-dot]``, output its commanded
    acceleration); its force also carries the friction compensation ``compensation @ v_used``, ``v_used`` the
    velocity it evaluates C at (``velocity_used[j] = (Cv, Dv)``: ``v_used = Cv x + Dv y``). The command passes the
    hardware's parts joint by joint (their own linear models); the plant integrates ``v' = f - friction @ v`` in
    sub-steps, the friction implicitly, as MuJoCo does (``friction = M^-1 C_f`` in acceleration units), the force
    moving it by ``gain`` (:func:`plant_against_model`).
    """
    hw = hardware_model(info, period, substeps)
    return compose_loop(controllers, hw, list(range(7)), period, substeps, friction=friction,
                        compensation=compensation, velocity_used=velocity_used, gain=gain)[0]


def analyze_joint(ctl: LinearJoint, info: HardwareInfo, joint: int, period: float, variant: str = "",
                  substeps: int = 10, gain: float | None = None) -> JointLoop:
    """The analysis of one joint's loop (:class:`JointLoop`), the plant integrated in ``substeps`` sub-steps;
    ``gain``: the plant's acceleration per commanded acceleration (None: 1, the model's inertia is the plant's)."""
    a_cl, open_loop = loop_systems(ctl, info, joint, period, substeps=substeps, gain=gain)
    eig = np.linalg.eigvals(a_cl)
    k = int(np.argmax(np.abs(eig)))
    radius = float(abs(eig[k]))
    crit = abs(float(np.angle(eig[k]))) / (2 * math.pi * period)
    gm, pm, fc = margins(open_loop, period)
    return JointLoop(joint=joint, variant=variant, spectral_radius=radius, critical_hz=crit, gain_margin_db=gm,
                     phase_margin_deg=pm, crossover_hz=fc, peak_sensitivity=peak_sensitivity(open_loop, period))


def analyze(spec: RunSpec) -> StabilityReport:
    """The linear analysis of the loop of a run: its controller (built as the run builds it, with its options and
    what it knows of its hardware) on its hardware profile, every joint and every linear model the controller
    declares (``linear_variants()``: the protocol :class:`~vgt7sim.control.base.LinearModel`).

    A controller without ``linear_variants`` (a user's own) gets a report with no joints (:attr:`~StabilityReport.
    available` False).
    """
    if not isinstance(spec, RunSpec):
        raise ParameterError(f"analyze() needs a RunSpec, got {spec!r}")
    res = spec.validate()
    model = controller_model(spec)
    ctl = make_controller(spec, model, np.random.default_rng(0))
    info = res.hardware.info()
    period = spec.settings.control_period
    variants = getattr(ctl, "linear_variants", None)
    if not callable(variants):
        return StabilityReport(res.controller_name, res.hardware.name, period, (),
                               note=": it declares no linear model (linear_variants())")
    missing = hardware_model(info, period, spec.settings.substeps).missing
    if missing:
        return StabilityReport(res.controller_name, res.hardware.name, period, (),
                               note=f": hardware part {', '.join(missing)} has no linear model (its linearize() "
                                    "returns None)")
    joints = []
    gain, friction, compensation = plant_against_model(spec, model)
    used = getattr(ctl, "linear_velocity_used", None)
    coupled = {}
    for variant, fn in variants().items():
        lins = [fn(j) for j in range(7)]
        for j in range(7):
            joints.append(analyze_joint(lins[j], info, j, period, variant, spec.settings.substeps,
                                        None if gain is None else float(gain[j, j])))
        vel = [used(j) if callable(used) else (np.zeros(lins[j].states), np.array([0.0, 1.0])) for j in range(7)]
        a_cl = coupled_loop(lins, vel, info, period, spec.settings.substeps, friction, compensation, gain)
        eig = np.linalg.eigvals(a_cl)
        k = int(np.argmax(np.abs(eig)))
        coupled[variant] = (float(abs(eig[k])), abs(float(np.angle(eig[k]))) / (2 * math.pi * period))
    note = ""
    if hasattr(ctl, "kp") and np.count_nonzero(ctl.kp - np.diag(np.diag(ctl.kp))):
        note = " (the gains' off-diagonal terms are left out)"
    if getattr(ctl, "linear_note", ""):
        note += f" ({ctl.linear_note})"
    note += screw_note(res.hardware.info().transmission, model, spec.model_params or Params.nominal(), period)
    return StabilityReport(res.controller_name, res.hardware.name, period, tuple(joints), note=note, coupled=coupled)
