"""The controller's own dynamics model: virtual work in the actuated coordinates (paper eqs 13-16).

For every rigid body i with mass m_i, inertia I_i and COM velocity Jacobian J_v,i (3 x 7),
angular Jacobian J_w,i, COM acceleration ``a_i = J_v,i q-ddot + b_v,i`` and angular
acceleration ``w-dot_i = J_w,i q-ddot + b_w,i`` (:func:`vgt7sim.model.frames.frame_motion`),
the principle of virtual work gives (eq 13)

    sum_i J_v,i^T (m_i (a_i - g)) + J_w,i^T (I_i w-dot_i + w_i x I_i w_i) = F + J^T f_tip - c q-dot

so that, in the form of eq 15,

    M(q) q-ddot + C(q, q-dot) = F + J^T f_tip,   with
    M = sum_i m_i J_v,i^T J_v,i + J_w,i^T I_i J_w,i,
    C = C_vel (Coriolis, centrifugal) + C_grav (gravity) + C_fric (viscous, c q-dot on the legs).

``f_tip`` [N] is the Cartesian force acting *on* the tool at the tip, in {0}; the paper's F_e
is the reaction the tool exerts on the work piece, ``f_tip = -F_e``.

Two body sets, both built from :class:`~vgt7sim.Params` (:class:`BodySet`): ``lumped`` (the
paper's: the two platforms and the end-effector, the legs neglected) and ``full`` (every body
of the MJCF). Never imports MuJoCo (architecture rule 1).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

import vgt7sim.libm as libm
import vgt7sim.linalg as la
from vgt7sim.errors import ParameterError, UnknownNameError, check_finite_array
from vgt7sim.model.frames import frame_motion
from vgt7sim.model.jets import DynamicsTerms
from vgt7sim.model.kernels import geometry, lumped_terms, pack_bodies
from vgt7sim.model.kinematics import check_limits
from vgt7sim.params import Params

BODY_SETS = ("lumped", "full")


@dataclass(frozen=True)
class BodySet:
    """Mass properties of the bodies a model accounts for, each attached to a frame of
    :func:`vgt7sim.model.frames.frame_motion`.

    Attributes:
        name: ``lumped``, ``full`` or a user label.
        frames: frame (MJCF body) name of each body, length nb.
        mass: masses [kg], shape (nb,).
        com: COM of each body in its frame [m], shape (nb, 3).
        inertia: inertia about the COM in the frame's axes [kg m^2], shape (nb, 3, 3).
    """

    name: str
    frames: tuple[str, ...]
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray

    @property
    def legs(self) -> bool:
        """Whether the set contains leg bodies."""
        return any(f.startswith("m") and "_" in f for f in self.frames)

    @classmethod
    def build(cls, params: Params, name: str) -> BodySet:
        """The ``lumped`` or ``full`` body set of ``params``."""
        if name not in BODY_SETS:
            raise UnknownNameError("body set", name, BODY_SETS)
        ee = params.end_effector_total()
        bodies = [("platform1", params.platform1.mass, params.platform1.com, params.platform1.inertia_matrix()),
                  ("platform2", params.platform2.mass, params.platform2.com, params.platform2.inertia_matrix()),
                  ("end_effector", ee.mass, ee.com, ee.inertia_matrix())]
        if name == "full":
            leg = params.leg
            for m in (1, 2):
                for side in "svp":
                    for part, mass, offset in (("cylinder", leg.cylinder_mass, leg.cylinder_com),
                                               ("rod", leg.rod_mass, -leg.rod_com_from_end)):
                        it, ia = leg.transverse_inertia(mass), leg.axial_inertia(mass)
                        # module 1 legs point along +y of their frame, module 2 legs along -x
                        com = (0.0, offset, 0.0) if m == 1 else (-offset, 0.0, 0.0)
                        inertia = np.diag((it, ia, it)) if m == 1 else np.diag((ia, it, it))
                        bodies.append((f"m{m}_{side}_{part}", mass, com, inertia))
        frames = tuple(b[0] for b in bodies)
        return cls(name=name, frames=frames, mass=np.array([b[1] for b in bodies], dtype=float),
                   com=np.array([b[2] for b in bodies], dtype=float),
                   inertia=np.array([b[3] for b in bodies], dtype=float))


#: The speed [m/s, rad/s] over which the model's dry friction turns from one sign to the other (``F_c tanh(v / v_c)``):
#: a compensation that does not chatter about rest.
COULOMB_VELOCITY = 1.0e-3


@dataclass(frozen=True)
class DriveModel:
    """The drive train a model believes behind each joint (7,) each: reflected inertia [kg, kg m^2] on M's diagonal,
    viscous [N s/m, N m s/rad] and dry [N, N m] friction in C (``b q-dot + F_c tanh(q-dot / v_c)``,
    :data:`COULOMB_VELOCITY`)."""

    inertia: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray

    def __post_init__(self) -> None:
        for name in ("inertia", "viscous", "coulomb"):
            arr = np.array(np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (7,)))
            if not (np.isfinite(arr).all() and (arr >= 0).all()):
                raise ParameterError(f"DriveModel.{name} must be 7 finite numbers >= 0, got {arr.tolist()}")
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """The drive's friction force at ``qd`` (..., 7) [N, N m]."""
        return self.viscous * qd + self.coulomb * libm.tanh(np.asarray(qd) / COULOMB_VELOCITY)

    def added(self, terms: DynamicsTerms, qd: np.ndarray) -> DynamicsTerms:
        """``terms`` with the drive in M and C."""
        return dataclasses.replace(terms, mass_matrix=terms.mass_matrix + np.diag(self.inertia),
                                   friction=terms.friction + self.friction(qd))


class DynamicsModel:
    """M(q) and C(q, q-dot) of the VGT-7 by virtual work.

    Args:
        params: the model's parameters (may differ from the plant's: model mismatch).
        body_set: ``"lumped"`` (paper, default), ``"full"`` (every MJCF body) or a :class:`BodySet`.
        drive: the drive train the model believes behind the joints (None: none, the paper's model).
    """

    def __init__(self, params: Params, body_set: str | BodySet = "lumped", drive: DriveModel | None = None) -> None:
        self.params = params
        self.drive = drive
        self.bodies = body_set if isinstance(body_set, BodySet) else BodySet.build(params, body_set)
        self._friction = params.joint_viscous
        self._g = np.array([0.0, 0.0, params.gravity])
        b = self.bodies
        packed = None if b.legs else pack_bodies(b.frames, b.mass, b.com, b.inertia)
        self._kernel = None if packed is None else (geometry(params), packed)  # fixed for the model's life

    @property
    def kernel_inputs(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(geom, bodies)`` of the compiled kernels (:mod:`vgt7sim.model.kernels`) for this model, or None when
        its body set hangs on frames they do not compute (the ``full`` set)."""
        return self._kernel

    @property
    def name(self) -> str:
        """Name of the body set."""
        return self.bodies.name

    # ------------------------------------------------------------------ reference path
    def terms_reference(self, q, qd, *, check: bool = True) -> DynamicsTerms:
        """All terms of eq 15, vectorised over leading batch dimensions (the reference)."""
        q = check_finite_array("q", q)
        qd = check_finite_array("qd", qd)
        b = self.bodies
        fm = frame_motion(q, qd, self.params, legs=b.legs, check=check)
        sub = fm.select(b.frames)
        rot, jw, omega, bias_w = sub.rot, sub.jw, sub.omega, sub.bias_w
        _, jc, _, bc = sub.point(b.com)
        inertia_w = la.matmul(la.matmul(rot, b.inertia), np.swapaxes(rot, -1, -2))
        m = b.mass
        mass_matrix = np.einsum("n,...nki,...nkj->...ij", m, jc, jc) + np.einsum(
            "...nki,...nkl,...nlj->...ij", jw, inertia_w, jw)
        iw = np.einsum("...nkl,...nl->...nk", inertia_w, omega)
        torque = np.einsum("...nkl,...nl->...nk", inertia_w, bias_w) + np.cross(omega, iw)
        velocity = np.einsum("n,...nki,...nk->...i", m, jc, bc) + np.einsum("...nki,...nk->...i", jw, torque)
        gravity = np.einsum("n,...nki,k->...i", m, jc, self._g)
        friction = self._friction * qd
        jtip = fm.jv[..., fm.index("tip"), :, :]
        terms = DynamicsTerms(mass_matrix=mass_matrix, velocity=velocity, gravity=gravity, friction=friction,
                              tip_jacobian=jtip)
        return terms if self.drive is None else self.drive.added(terms, qd)

    # ------------------------------------------------------------------ API
    def terms(self, q, qd, *, check: bool = True) -> DynamicsTerms:
        """All terms of eq 15 at one state (fast path for the lumped set) or a batch.

        Args:
            q: actuated coordinates (..., 7) [m, rad].
            qd: actuated velocities (..., 7) [m/s, rad/s].
            check: check the joint limits.
        """
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        if self._kernel is not None and q.shape == (7,) and qd.shape == (7,):
            if check:
                check_limits(q, self.params)
            terms = lumped_terms(q, qd, self.params, *self._kernel)
            return terms if self.drive is None else self.drive.added(terms, qd)
        return self.terms_reference(q, qd, check=check)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q), shape (..., 7, 7)."""
        q = np.asarray(q, dtype=float)
        return self.terms(q, np.zeros_like(q)).mass_matrix

    def bias(self, q, qd) -> np.ndarray:
        """C(q, q-dot) (Coriolis + gravity + friction) [N, N m], shape (..., 7)."""
        return self.terms(q, qd).bias

    def tip_force_map(self, q) -> np.ndarray:
        """J^T: actuated forces (7,) produced by a unit Cartesian tip force, shape (..., 7, 3)."""
        q = np.asarray(q, dtype=float)
        return np.swapaxes(self.terms(q, np.zeros_like(q)).tip_jacobian, -1, -2)

    def inverse(self, q, qd, qdd, f_tip=None, *, check: bool = True) -> np.ndarray:
        """Actuator forces for a motion: F = M q-ddot + C - J^T f_tip [N, N m], shape (..., 7)."""
        t = self.terms(q, qd, check=check)
        out = np.einsum("...ij,...j->...i", t.mass_matrix, np.asarray(qdd, float)) + t.bias
        if f_tip is not None:
            out = out - np.einsum("...ki,...k->...i", t.tip_jacobian, np.asarray(f_tip, float))
        return out

    def forward(self, q, qd, force, f_tip=None, *, check: bool = True) -> np.ndarray:
        """Accelerations: q-ddot = M^-1 (F - C + J^T f_tip) [m/s^2, rad/s^2], shape (..., 7)."""
        t = self.terms(q, qd, check=check)
        rhs = np.asarray(force, float) - t.bias
        if f_tip is not None:
            rhs = rhs + np.einsum("...ki,...k->...i", t.tip_jacobian, np.asarray(f_tip, float))
        return la.solve(t.mass_matrix, rhs[..., None])[..., 0]

    def energy(self, q, qd, *, check: bool = True) -> tuple[float, float]:
        """Kinetic ``q-dot^T M q-dot / 2`` and potential ``sum m g z`` energy [J] at one state."""
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        t = self.terms(q, qd, check=check)
        kinetic = 0.5 * la.dot(qd, la.matmul(t.mass_matrix, qd))
        sub = frame_motion(q, qd, self.params, legs=self.bodies.legs, check=check).select(self.bodies.frames)
        com = sub.point(self.bodies.com)[0]
        potential = float(self.params.gravity * la.matmul(self.bodies.mass, com[:, 2]))
        return kinetic, potential
