"""Computed-force control with a disturbance observer (``dob``): CFC that cancels the acceleration its model
does not explain.

Under CFC the plant moves as ``q-ddot = q-ddot_cmd + delta``, where ``q-ddot_cmd`` is the acceleration the
model was asked for and ``delta`` everything the model does not explain: the tool force (cutting, a task's
forces, disturbances), friction and mass errors. The observer estimates it from the last period, the time-delay
estimate

    delta_hat_k = (q-dot_k - q-dot_{k-1}) / T - q-ddot_cmd_{k-1},

low-pass filtered (first order, bandwidth ``bandwidth_hz``; 200 Hz by default), and commands

    q-ddot_cmd_k = q-ddot_d + Kp e + Kv e-dot - delta_hat_k,   F = M(q) q-ddot_cmd_k + C(q, q-dot).

Once the observer takes the disturbance out, what is left is what no one-period estimate can predict (the
random force redrawn every period, the cutting force flipping as the tool stops): the PD gains set how fast
that is corrected. By default the observer uses its own critically damped gains at 90 Hz
(``Kp = w^2``, ``Kv = 2 w``; ``natural_frequency_hz=None`` gives the case's CFC gains instead).

It uses only what CFC uses: the measured q and q-dot, the desired motion and the controller's own (lumped,
nominal) model; it never sees MuJoCo nor the force model. Its estimate of the tool force is the tip force
whose generalized force best explains ``M delta_hat``: ``f_hat = argmin |J^T f - M delta_hat|`` (recorded as
``f_tip_est``, next to the true ``f_ext``).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

import vgt7sim.linalg as la
from vgt7sim.control.base import STANDARD_DIAGNOSTICS, Action, Diagnostic, Observation, Setup
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.errors import ParameterError
from vgt7sim.lti import LinearJoint, difference_blend, linear_map
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.options import Option

#: Default observer bandwidth [Hz] (chosen with ``experiments/dob_study.py``; None: the raw estimate).
DEFAULT_BANDWIDTH_HZ: float | None = 200.0
#: Default natural frequency of the error dynamics [Hz]: critically damped gains Kp = w^2, Kv = 2 w
#: (chosen with ``experiments/dob_study.py``; None: the case's CFC gains).
DEFAULT_NATURAL_FREQUENCY_HZ: float | None = 90.0


def _positive(x: object) -> str | None:
    return None if x is None or x > 0 else "must be > 0"  # type: ignore[operator]


def critical_gains(natural_frequency_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Critically damped PD gains ``Kp = w^2 I``, ``Kv = 2 w I`` for ``w = 2 pi f`` [1/s^2], [1/s]."""
    if not (math.isfinite(natural_frequency_hz) and natural_frequency_hz > 0):
        raise ParameterError(f"natural frequency must be a finite number > 0 [Hz], got {natural_frequency_hz!r}")
    w = 2.0 * math.pi * natural_frequency_hz
    return np.full(7, w * w), np.full(7, 2.0 * w)


class DisturbanceObserverControl(ComputedForceControl):
    """CFC plus a time-delay disturbance observer (see the module docstring).

    Options (``setup.options``): ``bandwidth_hz``, the cut-off of the first-order filter on the estimate [Hz]
    (None: the raw estimate); ``natural_frequency_hz``, the observer's own critically damped gains [Hz] (None: the
    setup's gains).
    """

    name = "dob"
    diagnostics: ClassVar[dict[str, Diagnostic]] = {
        **{k: STANDARD_DIAGNOSTICS[k] for k in ("kp_norm", "kv_norm")},
        "disturbance": Diagnostic(shape=(7,), unit="m/s^2, rad/s^2"),
        "f_tip_est": Diagnostic(shape=(3,), unit="N"),
    }
    options: ClassVar[dict[str, Option]] = {
        "bandwidth_hz": Option(DEFAULT_BANDWIDTH_HZ, (float,), "Hz", "cut-off of the observer's low pass (None: raw)",
                               nullable=True, check=_positive),
        "natural_frequency_hz": Option(DEFAULT_NATURAL_FREQUENCY_HZ, (float,), "Hz",
                                       "critically damped gains Kp = w^2, Kv = 2 w (None: the setup's gains)",
                                       nullable=True, check=_positive),
    }

    def __init__(self, model: DynamicsModel, period: float, setup: Setup) -> None:
        super().__init__(model, period, setup)
        fn, bw = self.opts["natural_frequency_hz"], self.opts["bandwidth_hz"]
        nyquist = 0.5 / self.period
        if fn is not None and fn * 1.6 >= nyquist:
            raise ParameterError(f"controller {self.name}: option natural_frequency_hz = {fn:g} Hz is too fast for the "
                                 f"control rate (its poles must stay below {nyquist / 1.6:.0f} Hz)")
        if fn is not None:
            self.set_gains(*(np.diag(g) for g in critical_gains(fn)))
        self.bandwidth_hz = bw
        # exact discretisation of a first-order low pass at the control rate (1: no filter)
        self._blend = 1.0 if bw is None else difference_blend(bw, self.period)
        self.reset()

    def reset(self) -> None:
        self._prev_qd: np.ndarray | None = None
        self._prev_cmd: np.ndarray | None = None
        self._estimate = np.zeros(7)

    def step(self, obs: Observation) -> Action:
        """Forces for one control period: CFC with the estimated disturbance taken out of the command."""
        if self._prev_qd is not None:
            raw = (obs.qd - self._prev_qd) / self.period - self._prev_cmd
            self._estimate = self._estimate + self._blend * (raw - self._estimate)
        # eq 20 of CFC with the estimate taken out of the desired acceleration
        force, terms, cmd = self.computed_force(obs.q, obs.qd, obs.q_des, obs.qd_des, obs.qdd_des - self._estimate,
                                                self.kp, self.kv)
        self._prev_qd = np.array(obs.qd, dtype=float)
        self._prev_cmd = cmd
        jac = terms.tip_jacobian
        f_est = la.solve(la.matmul(jac, jac.T), la.matmul(jac, la.matmul(terms.mass_matrix, self._estimate)))
        return Action(force=force, diagnostics={"kp_norm": self._kp_norm, "kv_norm": self._kv_norm,
                                                "disturbance": self._estimate.copy(), "f_tip_est": f_est})

    def linear_joint(self, joint: int) -> LinearJoint:
        """One joint as a linear state space (input the measured ``[q, q-dot]``, output the commanded acceleration,
        the desired motion zero; states: the last q-dot, the last command, the estimate)."""
        kp, kv, b, period = float(self.kp[joint, joint]), float(self.kv[joint, joint]), self._blend, self.period

        def step(x: np.ndarray, y: np.ndarray):
            v_prev, cmd_prev, est = x
            est = est + b * ((y[1] - v_prev) / period - cmd_prev - est)
            u = -kp * y[0] - kv * y[1] - est
            return np.array([y[1], u, est]), np.array([u])

        return linear_map(step, 3, 2)
