"""The calibration's measurement model: what a tracker reads at a pose, as a function of the geometric parameters,
with its analytic Jacobian.

Pure numpy on the paper's closed-form kinematics (eqs 1-11); MuJoCo is never imported (architecture rule 1).

At pose k the robot's encoders read ``r_k`` (7,); the joints are ``q_k = r_k - o`` (``o`` the encoders' zero
offsets, :attr:`vgt7sim.Params.encoder_offset`); the tracker reads ``m_k = Q P(q_k; g) + c``, where ``P`` is the tip
of the kinematics with the geometry ``g = (b1, d1, b2, d2, h1)``, and ``(Q, c)`` takes {0} to the tracker's frame:
``Q = Exp(omega) = R_0T^T`` (a rotation vector ``omega``), ``c = -R_0T^T t_0T``. The parameter vector
(:data:`PARAMETER_NAMES`) holds the 5 geometric parameters, the 7 offsets and the 6 registration parameters
``(omega, c)``.

The Jacobian (:func:`measurement_jacobian`) is exact, column by column:

* **b, d of a module**: differentiating the two loop closures ``2b + v e^{i gamma} = p e^{i beta}`` and
  ``s e^{i alpha} + 2d e^{i theta} = p e^{i beta}`` at fixed legs gives the angles' derivatives in closed form
  (:func:`module_geometry_rates`), the platform centre ``O = -b + s e^{i alpha} + d e^{i theta}`` follows, and the
  tip composes them as it composes the legs' Jacobian (:func:`vgt7sim.model.jets.compose_tip`);
* **h1**: ``u3(2)``, the axis along which h1 carries the tip;
* **an offset**: minus the tip Jacobian's column of its joint (the twist's is zero: the tip lies on the twist axis,
  so no tip measurement sees the twist encoder's offset);
* **omega**: ``-Q [P]x J_r(omega)`` (``J_r`` the right Jacobian of SO(3)); **c**: the identity.

The tests hold it to central finite differences (rel. 1e-6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vgt7sim.model.jets import PlatformJets, compose_tip
from vgt7sim.model.kinematics import tip_jets
from vgt7sim.model.rotations import exp_so3, log_so3, right_jacobian_so3, skew
from vgt7sim.model.vgt import module_angles
from vgt7sim.params import Module, Params

#: The geometric parameters, then the encoder offsets, then the registration (the tracker's pose).
GEOMETRY_NAMES = ("b1", "d1", "b2", "d2", "h1")
OFFSET_NAMES = ("s1_offset", "v1_offset", "p1_offset", "s2_offset", "v2_offset", "p2_offset", "psi3_offset")
REGISTRATION_NAMES = ("rot_x", "rot_y", "rot_z", "trans_x", "trans_y", "trans_z")
PARAMETER_NAMES = GEOMETRY_NAMES + OFFSET_NAMES + REGISTRATION_NAMES
#: Units of the parameters, in order.
PARAMETER_UNITS = ("m",) * 5 + ("m",) * 6 + ("rad",) + ("rad",) * 3 + ("m",) * 3
#: The scale of each parameter [its unit]: the size of the error a calibration expects to find. The fit and the
#: identifiability analysis work in the parameters divided by it (1 mm, 1 mrad; the tracker's pose 10 mrad, 10 mm).
PARAMETER_SCALES = np.array([1e-3] * 5 + [1e-3] * 6 + [1e-3] + [1e-2] * 3 + [1e-2] * 3)
N_PARAMETERS = len(PARAMETER_NAMES)
#: How a report shows each parameter (unit and factor from SI).
DISPLAY = tuple(("mm", 1e3) if u == "m" else ("mrad", 1e3) for u in PARAMETER_UNITS)


@dataclass(frozen=True)
class Geometry:
    """A point of the parameter space, split as the measurement model reads it.

    Attributes:
        params: the kinematic parameters (b, d of each module and h1 from it; the rest only rides along).
        offset: the encoders' zero offsets (7,) [m, rad].
        rotation: Q (3, 3), {0} to the tracker's frame.
        translation: c (3,) [m], {0}'s origin in the tracker's frame.
    """

    params: Params
    offset: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray


def unpack(x: np.ndarray, base: Params) -> Geometry:
    """The :class:`Geometry` of a parameter vector ``x`` (:data:`PARAMETER_NAMES`), the rest of ``base`` kept."""
    x = np.asarray(x, dtype=float)
    params = with_geometry(base, x[:5], x[5:12])
    return Geometry(params=params, offset=x[5:12].copy(), rotation=exp_so3(x[12:15]), translation=x[15:18].copy())


def with_geometry(base: Params, geometry: np.ndarray, offset: np.ndarray) -> Params:
    """``base`` with b1, d1, b2, d2, h1 set from ``geometry`` (5,) and the encoder offsets from ``offset`` (7,)."""
    b1, d1, b2, d2, h1 = (float(v) for v in geometry)
    return base.replace(module1=Module(b=b1, d=d1), module2=Module(b=b2, d=d2), h1=h1,
                        encoder_offset=tuple(float(v) for v in offset))


def pack(params: Params, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The parameter vector of a model ``params`` (its geometry and encoder offsets) and a registration."""
    m1, m2 = params.module1, params.module2
    return np.concatenate(([m1.b, m1.d, m2.b, m2.d, params.h1], params.encoder_offset, log_so3(rotation),
                           np.asarray(translation, dtype=float)))


def module_geometry_rates(s, v, p, b: float, d: float) -> tuple[np.ndarray, ...]:
    """The module's angles and their derivatives with respect to its geometry at fixed legs.

    Args:
        s, v, p: leg lengths [m], one batch shape B (entries that cannot be assembled come out NaN).
        b, d: half base and half top widths [m].

    Returns:
        ``(alpha, theta, d_alpha/d_b, d_theta/d_b, d_alpha/d_d, d_theta/d_d)`` [rad, rad/m], each shape B.
    """
    ang = module_angles(s, v, p, b, d, strict=False)
    e_t, e_g = np.exp(1j * ang.theta), np.exp(1j * ang.gamma)
    sin_d = np.sin(ang.beta - ang.gamma)
    sin_e, cos_e = np.sin(ang.alpha - ang.theta), np.cos(ang.alpha - ang.theta)

    def solve(r1, r2):
        # loop 1: i p beta' e^{i beta} - i v gamma' e^{i gamma} = r1; loop 2: i s alpha' e^{i alpha}
        # + 2 i d theta' e^{i theta} = i p beta' e^{i beta} + r2 (r1, r2: the derivative of the rest)
        beta_x = -(r1 * np.conj(e_g)).real / (p * sin_d)
        k = (1j * p * beta_x * np.exp(1j * ang.beta) + r2) * np.conj(e_t)
        alpha_x = -k.real / (s * sin_e)
        theta_x = (k.imag - s * alpha_x * cos_e) / (2.0 * d)
        return alpha_x, theta_x

    zero = np.zeros_like(e_t)
    a_b, t_b = solve(2.0 + zero, zero)          # d/db of 2b: 2
    a_d, t_d = solve(zero, -2.0 * e_t)          # d/dd of 2d e^{i theta} at fixed theta, moved to the right
    return ang.alpha, ang.theta, a_b, t_b, a_d, t_d


def _platform_geometry(s, v, p, mod: Module) -> PlatformJets:
    """A platform's angle and centre with their derivatives w.r.t. (b, d) in the slots of (s, v) of
    :class:`PlatformJets` (the third slot zero), for :func:`compose_tip`."""
    alpha, theta, a_b, t_b, a_d, t_d = module_geometry_rates(s, v, p, mod.b, mod.d)
    e_a, e_t = np.exp(1j * alpha), np.exp(1j * theta)
    centre = -mod.b + s * e_a + mod.d * e_t
    c_b = -1.0 + 1j * s * a_b * e_a + 1j * mod.d * t_b * e_t
    c_d = e_t + 1j * s * a_d * e_a + 1j * mod.d * t_d * e_t
    zero = np.zeros_like(s)
    return PlatformJets(theta=theta, j_theta=(t_b, t_d, zero), v_theta=zero, b_theta=zero, ch=centre.real,
                        cz=centre.imag, j_ch=(c_b.real, c_d.real, zero), j_cz=(c_b.imag, c_d.imag, zero),
                        v_ch=zero, v_cz=zero, b_ch=zero, b_cz=zero)


def tip_geometry_jacobian(q: np.ndarray, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """The tip and its derivatives with respect to (b1, d1, b2, d2, h1) at the joints ``q``.

    Args:
        q: joints (N, 7) [m, rad] (no limit check: a fit may wander past them).
        params: the geometry.

    Returns:
        ``(tip, jac)``: (N, 3) [m] and (N, 3, 5) [m/m]; NaN rows where a module cannot be assembled.
    """
    q = np.asarray(q, dtype=float)
    pl1 = _platform_geometry(q[:, 0], q[:, 1], q[:, 2], params.module1)
    pl2 = _platform_geometry(q[:, 3], q[:, 4], q[:, 5], params.module2)
    pos, rows, _, _ = compose_tip(pl1, pl2, params.h1, sin=np.sin, cos=np.cos)
    tip = np.stack(pos, axis=-1)
    jac = np.empty(q.shape[:1] + (3, 5))
    for i, row in enumerate(rows):
        jac[:, i, 0], jac[:, i, 1], jac[:, i, 2], jac[:, i, 3] = row[0], row[1], row[3], row[4]
    st1, ct1, st2, ct2 = np.sin(pl1.theta), np.cos(pl1.theta), np.sin(pl2.theta), np.cos(pl2.theta)
    jac[:, :, 4] = np.stack((st2, -st1 * ct2, ct1 * ct2), axis=-1)  # u3(2): P = O2 + h1 u3(2)
    return tip, jac


def predict(x: np.ndarray, readings: np.ndarray, base: Params) -> np.ndarray:
    """What the tracker reads at the encoder readings ``readings`` (N, 7) under the parameters ``x``: (N, 3) [m]
    (NaN rows for poses that cannot be assembled)."""
    return measurement_jacobian(x, readings, base, jacobian=False)[0]


def measurement_jacobian(x: np.ndarray, readings: np.ndarray, base: Params, *,
                         jacobian: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """The predicted tracker readings and their analytic Jacobian with respect to the parameters.

    Args:
        x: parameter vector (:data:`PARAMETER_NAMES`), shape (18,).
        readings: encoder readings (N, 7) [m, rad].
        base: the parameters not calibrated (masses and the rest).
        jacobian: also the Jacobian.

    Returns:
        ``(m, jac)``: (N, 3) [m] and (N, 3, 18); NaN rows for poses whose joints cannot be assembled.
    """
    g = unpack(x, base)
    readings = np.asarray(readings, dtype=float)
    q = readings - g.offset
    if not jacobian:
        tip = tip_jets(q, np.zeros_like(q), g.params, check=False, strict=False).pos
        return tip @ g.rotation.T + g.translation, None
    tip, j_geom = tip_geometry_jacobian(q, g.params)
    j_tip = tip_jets(q, np.zeros_like(q), g.params, check=False, strict=False).jac  # dP/dq (N, 3, 7)
    rot = g.rotation
    m = tip @ rot.T + g.translation
    jac = np.empty(q.shape[:1] + (3, N_PARAMETERS))
    jac[:, :, 0:5] = np.einsum("ij,njk->nik", rot, j_geom)
    jac[:, :, 5:12] = -np.einsum("ij,njk->nik", rot, j_tip)
    jac[:, :, 12:15] = -np.einsum("ij,njk,kl->nil", rot, skew(tip), right_jacobian_so3(x[12:15]))
    jac[:, :, 15:18] = np.eye(3)
    return m, jac
