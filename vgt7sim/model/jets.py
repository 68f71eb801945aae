"""Result types shared by the reference kinematics and the compiled fast path, and the closed form of the tip.

The tool tip is ``P = O1 + Rx(theta1) w`` with ``w = (-h(O2) + h1 sin theta2, 0, z(O2) + h1 cos theta2)``,
``O1`` and ``O2`` the platform centres in their module planes (spec "Stacking"). :func:`tip_position` and
:func:`compose_tip` write it, and its Jacobian, velocity and acceleration bias, for numpy arrays (the
vectorised reference, :mod:`vgt7sim.model.kinematics`) and plain floats alike: the caller passes ``sin`` and
``cos`` (``math`` or ``numpy``). The compiled one-configuration kernels of :mod:`vgt7sim.model.kernels` write
the same closed form in nopython code; the tests hold them to this within 1e-12, and the generic rigid-body
composition of :func:`vgt7sim.model.frames.frame_motion` is the independent reference for both.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np


@dataclass(frozen=True)
class TipJets:
    """Tip position with its Jacobian, velocity and acceleration bias; batch shape B.

    Attributes:
        pos: tip position P [m], shape B + (3,).
        jac: dP/dq, shape B + (3, 7); the psi3 column is zero.
        vel: P-dot = jac q-dot [m/s], B + (3,).
        bias: J-dot q-dot [m/s^2], B + (3,), so that P-ddot = jac q-ddot + bias.
    """

    pos: np.ndarray
    jac: np.ndarray
    vel: np.ndarray
    bias: np.ndarray


@dataclass(frozen=True)
class DynamicsTerms:
    """The terms of eq 15 at one state (or a batch; leading dims B).

    Attributes:
        mass_matrix: M(q) [kg, kg m, kg m^2], shape B + (7, 7).
        velocity: Coriolis and centrifugal forces C_vel(q, q-dot) [N, N m], B + (7,).
        gravity: gravity forces C_grav(q) [N, N m], B + (7,).
        friction: viscous friction c q-dot on the legs [N], B + (7,).
        tip_jacobian: J (3, 7) for the map J^T of a tip force [m/m], B + (3, 7).
    """

    mass_matrix: np.ndarray
    velocity: np.ndarray
    gravity: np.ndarray
    friction: np.ndarray
    tip_jacobian: np.ndarray

    @property
    def bias(self) -> np.ndarray:
        """C(q, q-dot) = C_vel + C_grav + C_fric [N, N m], B + (7,)."""
        return self.velocity + self.gravity + self.friction


class PlatformJets(NamedTuple):
    """A module's platform in its own plane: angle theta and centre (h, z) = (ch, cz), with their jets.

    Fields are floats (one configuration) or arrays of one batch shape B. ``j_*`` are 3-tuples of partial
    derivatives w.r.t. the module's legs (s, v, p) [rad/m, m/m]; ``v_*`` velocities [rad/s, m/s]; ``b_*``
    accelerations at zero leg acceleration [rad/s^2, m/s^2].
    """

    theta: Any
    j_theta: tuple
    v_theta: Any
    b_theta: Any
    ch: Any
    cz: Any
    j_ch: tuple
    j_cz: tuple
    v_ch: Any
    v_cz: Any
    b_ch: Any
    b_cz: Any


Trig = Callable[[Any], Any]


def _lever(m1: Any, m2: Any, h1: float, sin: Trig, cos: Trig) -> tuple:
    """``(st1, ct1, st2, ct2, w0, w2)``: the platform angles' sines and cosines and ``w`` (O1 -> P in {1})."""
    st2, ct2 = sin(m2.theta), cos(m2.theta)
    st1, ct1 = sin(m1.theta), cos(m1.theta)
    return st1, ct1, st2, ct2, -m2.ch + h1 * st2, m2.cz + h1 * ct2


def tip_position(m1: Any, m2: Any, h1: float, *, sin: Trig, cos: Trig) -> tuple:
    """Tip position P in {0} [m] as a 3-tuple, from the two platforms (reads ``theta``, ``ch``, ``cz``)."""
    st1, ct1, _, _, w0, w2 = _lever(m1, m2, h1, sin, cos)
    return (w0, m1.ch - st1 * w2, m1.cz + ct1 * w2)


def compose_tip(m1: Any, m2: Any, h1: float, *, sin: Trig, cos: Trig) -> tuple[tuple, tuple, tuple, tuple]:
    """Tip position, Jacobian, velocity and bias from the two modules' platform jets.

    Args:
        m1, m2: :class:`PlatformJets` of module 1 and module 2.
        h1: platform-2 centre to tip [m].
        sin, cos: ``math.sin``/``math.cos`` for floats, ``numpy.sin``/``numpy.cos`` for arrays.

    Returns:
        ``(pos, jac, vel, bias)``: 3-tuples; ``jac`` is 3 rows of 7 entries (the module-1 columns of the
        first row and the psi3 column are the float 0.0).
    """
    st1, ct1, st2, ct2, w0, w2 = _lever(m1, m2, h1, sin, cos)
    vt2, bt2 = m2.v_theta, m2.b_theta
    jw0 = [-m2.j_ch[x] + h1 * ct2 * m2.j_theta[x] for x in range(3)]
    jw2 = [m2.j_cz[x] - h1 * st2 * m2.j_theta[x] for x in range(3)]
    vw0 = -m2.v_ch + h1 * ct2 * vt2
    vw2 = m2.v_cz - h1 * st2 * vt2
    bw0 = -m2.b_ch + h1 * (ct2 * bt2 - st2 * vt2 * vt2)
    bw2 = m2.b_cz - h1 * (st2 * bt2 + ct2 * vt2 * vt2)
    vt1, bt1 = m1.v_theta, m1.b_theta
    pos = (w0, m1.ch - st1 * w2, m1.cz + ct1 * w2)
    jac = (
        (0.0, 0.0, 0.0, jw0[0], jw0[1], jw0[2], 0.0),
        (*(m1.j_ch[x] - ct1 * w2 * m1.j_theta[x] for x in range(3)), *(-st1 * jw2[x] for x in range(3)), 0.0),
        (*(m1.j_cz[x] - st1 * w2 * m1.j_theta[x] for x in range(3)), *(ct1 * jw2[x] for x in range(3)), 0.0),
    )
    vel = (vw0, m1.v_ch - ct1 * w2 * vt1 - st1 * vw2, m1.v_cz - st1 * w2 * vt1 + ct1 * vw2)
    bias = (
        bw0,
        m1.b_ch - ct1 * w2 * bt1 + st1 * w2 * vt1 * vt1 - 2.0 * ct1 * vt1 * vw2 - st1 * bw2,
        m1.b_cz - st1 * w2 * bt1 - ct1 * w2 * vt1 * vt1 - 2.0 * st1 * vt1 * vw2 + ct1 * bw2,
    )
    return pos, jac, vel, bias
