"""The drive train behind each joint: a motor turning a ball screw on a leg (a gear on the twist), as MuJoCo models
it on the actuated joint itself.

* **reflected inertia** ``m = J (2 pi / lead)^2`` on a leg [kg] (``J`` the rotor's inertia [kg m^2], ``lead`` the
  screw's lead [m]), ``J G^2`` on the twist [kg m^2] (``G`` its gear ratio), or given directly: MuJoCo's joint
  ``armature``, which adds ``m`` to the joint's diagonal of the mass matrix, so to the actuated coordinate's own;
* **dry (Coulomb) friction** ``F_c`` at the joint [N, N m]: MuJoCo's joint ``frictionloss``, a friction force that
  the constraint solver keeps within ``+-F_c``: the joint stays at rest while the other forces on it stay below
  ``F_c`` (breakaway), and moves against ``F_c`` once they exceed it;
* **viscous friction** ``b`` at the joint [N s/m, N m s/rad]: added to the joint's own damping (the legs' ``Params.
  friction``).

The drive acts inside MuJoCo (:meth:`Drive.mjcf_joint_attributes`); the force the plant records is the actuator's,
the motor's force before the drive's inertia and friction take their share. A controller is told the drive
(:class:`DriveInfo`), and what it does with it is its own: its model's M and C are not changed by this part (a
controller that compensates the drive adds ``m`` to M's diagonal and the friction to C). Its linear model passes the
A transmission (:class:`~vgt7sim.hardware.part.Transmission`), it has no place in the command's chain: the drive changes
the plant's joints, and the analyses take its terms (:meth:`DriveInfo.model_terms`) into the plant's model (the
stability analysis sets them against the model's, ``vgt7sim analyze``; the bound's plant has them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vgt7sim.errors import ParameterError
from vgt7sim.hardware.contract import PartInfo
from vgt7sim.hardware.part import Transmission, per_joint
from vgt7sim.model.dynamics import DriveModel

__all__ = ["Drive", "DriveInfo", "reflected_inertia"]


def reflected_inertia(rotor_inertia: float, *, lead: float | None = None, gear: float | None = None) -> float:
    """The inertia a rotor of ``rotor_inertia`` [kg m^2] reflects onto its joint: ``J (2 pi / lead)^2`` [kg] through
    a screw of ``lead`` [m], or ``J gear^2`` [kg m^2] through a gear."""
    if (lead is None) == (gear is None):
        raise ParameterError("reflected_inertia() needs a screw lead [m] or a gear ratio, one of the two")
    ratio = 2.0 * math.pi / lead if lead is not None else gear
    if not (math.isfinite(rotor_inertia) and rotor_inertia >= 0 and math.isfinite(ratio) and ratio > 0):
        raise ParameterError(f"reflected_inertia(): rotor inertia {rotor_inertia!r} kg m^2 must be >= 0 and the "
                             f"lead or gear must be > 0, got lead {lead!r}, gear {gear!r}")
    return rotor_inertia * ratio * ratio


@dataclass(frozen=True)
class DriveInfo(PartInfo):
    """What a controller may know of its drives (7,) each: reflected inertia [kg, kg m^2], viscous friction
    [N s/m, N m s/rad] and dry friction [N, N m] at the joint."""

    kind: ClassVar[str] = "drive"
    role: ClassVar[str] = "transmission"
    acts: ClassVar[str] = "substep"
    reflected_inertia: tuple[float, ...] = (0.0,) * 7
    viscous: tuple[float, ...] = (0.0,) * 7
    coulomb: tuple[float, ...] = (0.0,) * 7
    screw_stiffness: tuple[float, ...] = (0.0,) * 7
    screw_damping: tuple[float, ...] = (0.0,) * 7
    encoder: str = "leg"

    def model_terms(self) -> DriveModel:
        """What the drives add to a dynamics model's terms (reflected inertia, viscous and dry friction): the
        plant's truth for the analyses, what a controller told of them believes."""
        return DriveModel(inertia=self.reflected_inertia, viscous=self.viscous, coulomb=self.coulomb)


@dataclass(frozen=True)
class Drive(Transmission):
    """The drive train of each joint, realised by MuJoCo on the actuated joints (module docstring).

    Attributes:
        reflected_inertia: (7,) or one number [kg on a leg, kg m^2 on the twist] (:func:`reflected_inertia`).
        viscous: viscous friction (7,) [N s/m, N m s/rad], added to the joint's own.
        coulomb: dry friction (7,) [N, N m].
        screw_stiffness: each leg's ball screw's axial stiffness (7,) [N/m] (0: rigid; the twist's must be 0): a
            spring joint of its own between the motor's nut and the leg's rod (:mod:`vgt7sim.sim.mjcf`), the
            drive's inertia on the motor's side.
        screw_damping: the screw's axial damping (7,) [N s/m].
        encoder: where the encoders read a compliant leg: ``leg`` (its length) or ``motor`` (the motor's side,
            the screw's give unseen).
    """

    reflected_inertia: object = 0.0
    viscous: object = 0.0
    coulomb: object = 0.0
    screw_stiffness: object = 0.0
    screw_damping: object = 0.0
    encoder: str = "leg"

    def __post_init__(self) -> None:
        for name in ("reflected_inertia", "viscous", "coulomb", "screw_stiffness", "screw_damping"):
            value = per_joint(f"drive {name}", getattr(self, name))
            if (value > (1e12 if name == "screw_stiffness" else 1e6)).any():
                raise ParameterError(f"drive {name} {value.tolist()} is beyond what a drive has")
            object.__setattr__(self, name, value)
        if self.screw_stiffness[6] or self.screw_damping[6]:
            raise ParameterError("drive: the twist has no screw; its screw_stiffness and screw_damping must be 0 (a "
                                 "gear's give is not modelled)")
        if ((self.screw_damping > 0) & (self.screw_stiffness == 0)).any():
            raise ParameterError("drive: a screw_damping needs the screw_stiffness of its leg (0: a rigid screw)")
        if self.encoder not in ("leg", "motor"):
            raise ParameterError(f"drive: encoder must be 'leg' or 'motor' (where a compliant leg is read), got "
                                 f"{self.encoder!r}")
        if self.encoder == "motor" and not self.screw_stiffness.any():
            raise ParameterError("drive: encoder = 'motor' reads the motor's side of a compliant screw, but every screw "
                                 "is rigid (screw_stiffness 0): give the legs' screw_stiffness, or encoder = 'leg'")

    def mjcf_joint_attributes(self) -> list[dict[str, float]]:
        """MuJoCo's ``armature``, ``frictionloss`` and (added) ``damping`` of the seven actuated joints, and a leg's
        ``screw_stiffness`` and ``screw_damping`` (:data:`vgt7sim.sim.mjcf.SCREW_ATTRIBUTES`: the spring joint)."""
        out = []
        for m, b, fc, k, c in zip(self.reflected_inertia.tolist(), self.viscous.tolist(), self.coulomb.tolist(),
                                  self.screw_stiffness.tolist(), self.screw_damping.tolist(), strict=True):
            out.append({name: v for name, v in (("armature", m), ("frictionloss", fc), ("damping", b),
                                                 ("screw_stiffness", k), ("screw_damping", c)) if v})
        return out

    def describe(self) -> DriveInfo:
        return DriveInfo(reflected_inertia=tuple(self.reflected_inertia.tolist()), viscous=tuple(self.viscous.tolist()),
                         coulomb=tuple(self.coulomb.tolist()), screw_stiffness=tuple(self.screw_stiffness.tolist()),
                         screw_damping=tuple(self.screw_damping.tolist()), encoder=self.encoder)

    def __repr__(self) -> str:
        def show(a: np.ndarray) -> str:
            return "[" + ", ".join(f"{x:g}" for x in a) + "]"

        screw = f", screw {show(self.screw_stiffness[:6] * 1e-6)} N/um" if self.screw_stiffness.any() else ""
        return (f"Drive(inertia {show(self.reflected_inertia)}, viscous {show(self.viscous)}, dry "
                f"{show(self.coulomb)}{screw})")
