"""dob-hw whose Kalman filter is designed from what the task declares (``dob-kf``): the acceleration the task's white
force gives each joint, and the drift of its tool force, in place of dob-hw's one guess for every joint.

dob-hw's filter assumes 1 m/s^2 of white acceleration and 1 m/s^2 per period of drift on every joint. On
``budget``'s 1 um counts that filter's disturbance estimate follows the counts at about 300 Hz, and the force
``F = M a`` multiplies its noise by the legs' apparent masses (18-28 kg on M's diagonal, as much again off it): the
command sits at its 100 N limit in 38 % of periods while the force the task needs is below 81 N.

``dob-kf`` keeps dob-hw's structure (per joint: the extended state ``[q, v, f, d]``, the Smith predictor over the
delay, the tracking law, the limits with the applied force remembered) and designs each joint's filter from:

- the counts: the variance of a count's uniform error and the sensor's noise (``q^2 / 12 + sigma^2``), as dob-hw;
- the task's white force ``w`` (:class:`~vgt7sim.control.base.TaskForces`, redrawn every period): the joint's
  white acceleration is the diagonal of ``M^-1 J^T W J M^-1``, at the home configuration, plus the option
  ``acceleration_noise`` for what the task does not declare;
- the tool force's drift, ``tool_force_drift`` newtons per period at the tip (a cutting force turning with the
  path) through the same ``M^-1 J^T``, plus ``disturbance_drift`` on every joint (the model's own errors).

A task that declares no force leaves only the two floors: a filter as slow as its measurements allow.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.control.base import Action, Diagnostic, Observation
from vgt7sim.control.hdob import HardwareObserverControl, _design
from vgt7sim.options import Option, within

#: The floors of the filter's noise model on every joint, and the tool force's drift per period: chosen with
#: ``experiments/controller_limits.py`` (``docs/results/observer.md``).
ACCELERATION_FLOOR = 0.05
DRIFT_FLOOR = 0.01
TOOL_FORCE_DRIFT_N = 2.0
CUTTING_SPEED = 5e-3


class TaskNoiseObserverControl(HardwareObserverControl):
    """dob-hw with each joint's Kalman filter designed from the task's declared forces (module docstring).

    Options: dob-hw's (``natural_frequency_hz``, ``margins``, ``noise_floor`` mean the same; ``acceleration_noise``
    and ``disturbance_drift`` are here what is added to the task's on every joint), and ``tool_force_drift``.
    """

    name = "dob-kf"
    diagnostics: ClassVar[dict[str, Diagnostic]] = {
        **HardwareObserverControl.diagnostics,
        "position_estimate": Diagnostic(shape=(7,), unit="m, rad"),
        "velocity_estimate": Diagnostic(shape=(7,), unit="m/s, rad/s"),
    }
    faster_tracking_hz = (120.0, 100.0, 85.0, 70.0)
    options: ClassVar[dict[str, Option]] = {
        **HardwareObserverControl.options,
        "natural_frequency_hz": dataclasses.replace(
            HardwareObserverControl.options["natural_frequency_hz"],
            doc="tracking poles, a pair of damping 0.8 at this frequency (None: the fastest of 120, 100, 85, 70, 60, "
                "50, 40, 30, 20 Hz that keeps the margins on its hardware, the slowest joint's for all)"),
        "acceleration_noise": Option(ACCELERATION_FLOOR, (float,), "m/s^2",
                                     "RMS of the unpredictable acceleration on every joint beyond the task's white "
                                     "force, redrawn every period", check=within(1e-6, 1e6)),
        "disturbance_drift": Option(DRIFT_FLOOR, (float,), "m/s^2",
                                    "RMS change per period of the disturbance on every joint beyond the tool force's",
                                    check=within(1e-6, 1e6)),
        "tool_force_drift": Option(TOOL_FORCE_DRIFT_N, (float,), "N",
                                   "RMS change per period of the task's tool force to cancel (0: none), where the "
                                   "task declares a force", check=within(0.0, 1e6)),
        "cutting_speed": Option(CUTTING_SPEED, (float,), "m/s",
                                "the planned tip speed from which the declared cutting force is carried by the "
                                "command (ramped in from rest; 0: not carried, left to the estimate)",
                                check=within(0.0, 10.0)),
    }

    def __init__(self, model, period: float, setup) -> None:
        super().__init__(model, period, setup)
        if self.opts["natural_frequency_hz"] is None and len({g.fn_hz for g in self.groups}) > 1:
            common = min(g.fn_hz for g in self.groups)  # the legs move the tip together: one pace for all joints
            hw = setup.hardware
            self.groups = [_design(hw, joints, tau, self.period, self.delay, common, noise, self.opts["margins"])
                           for joints, tau, noise in self.noise_models()]

    def step(self, obs: Observation) -> Action:
        """dob-hw's period, the filtered position and velocity reported."""
        action = super().step(obs)
        return Action(force=action.force, diagnostics={**action.diagnostics, "position_estimate": self.estimate(0),
                                                       "velocity_estimate": self.estimate(1)})

    def noise_models(self) -> list[tuple[np.ndarray, float, dict]]:
        """One group per joint, its noise model from the task's forces through ``M^-1 J^T`` at the home
        configuration (:meth:`joint_noise`)."""
        hw = self.setup.hardware
        taus = np.asarray(hw.lag_time_constant, dtype=float)
        pos_noise = np.sqrt(hw.position_variance)
        white, drift = self.joint_noise()
        return [(np.array([j]), float(taus[j]), self.measurement_noise(float(pos_noise[j])) | {
            "acceleration": float(white[j]), "drift": float(drift[j])}) for j in range(7)]

    def joint_noise(self) -> tuple[np.ndarray, np.ndarray]:
        """Each joint's white acceleration and drift per period (RMS, 7 each) [m/s^2, rad/s^2]: the task's white
        force and the tool force's drift through ``M^-1 J^T`` at the home configuration, each with its floor."""
        q = self.model.params.q_home
        terms = self.model.terms(q, np.zeros(7), check=False)
        mj = la.solve(terms.mass_matrix, terms.tip_jacobian.T)  # (7, 3): a unit tool force's joint accelerations
        tf = self.setup.task_forces
        w = np.zeros(3) if tf is None else np.asarray(tf.white_variance, dtype=float)
        drift_n = 0.0 if tf is None else self.opts["tool_force_drift"]
        white2 = (mj * mj * w[None, :]).sum(axis=1)  # the diagonal of M^-1 J^T W J M^-1, summed in one order
        drift2 = drift_n**2 * (mj * mj).sum(axis=1)
        return (np.sqrt(white2 + self.opts["acceleration_noise"] ** 2),
                np.sqrt(drift2 + self.opts["disturbance_drift"] ** 2))


    def expected_tool_force(self, obs, q: np.ndarray) -> np.ndarray | None:
        """The declared cutting force ``-F0 V/|V|`` against the planned tip velocity, carried by ``J^T``: in full
        from the planned speed ``cutting_speed`` up, in proportion below it (near a stop the plan's direction and
        the tip's may differ: there the estimate carries it)."""
        tf, v_on = self.setup.task_forces, self.opts["cutting_speed"]
        if tf is None or tf.cutting_force == 0 or v_on == 0:
            return None
        jac = self.model.terms(q, np.zeros(7), check=False).tip_jacobian  # (3, 7)
        vel = la.matmul(jac, np.asarray(obs.qd_des, dtype=float))
        speed = la.norm(vel)
        if speed == 0:
            return np.zeros(7)
        f_tool = -tf.cutting_force * min(1.0, speed / v_on) * vel / speed
        return -la.matmul(jac.T, f_tool)
