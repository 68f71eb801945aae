"""MJCF of the VGT-7 plant, generated from :class:`~vgt7sim.Params` and :class:`~vgt7sim.PlantSettings`.

``mjcf/vgt7.xml`` (the robot) and ``mjcf/scene.xml`` (floor, light, cameras; includes the
robot) are written by :func:`write_mjcf` (``vgt7sim mjcf``) and committed; a test checks that
the committed files are current. Perturbed plants (mismatch studies) are compiled in memory
from a perturbed ``Params`` with :func:`load_model`, the files on disk staying nominal.

The model is written in the assembled ``home`` pose, so ``qpos0`` is exactly assembled, and
every joint value equals the spec's coordinate:

* module 1 (in {0}): ``alpha1``, ``s1``, ``A11_1`` (platform hinge at A11, value theta1 - alpha1),
  ``gamma1``, ``v1``, ``beta1``, ``p1``;
* module 2 (on platform 1, in {1}): the same names with 2;
* ``psi3``, the twist.

Each module's two loops are closed at B11 by site-based ``<connect>`` equalities
(rod ``v`` end to platform, rod ``p`` end to platform).
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

import vgt7sim.linalg as la
from vgt7sim.files import atomic_write_text
from vgt7sim.hardware.actuators import JOINT_ATTRIBUTES
from vgt7sim.model.vgt import module_angles
from vgt7sim.params import Params
from vgt7sim.sim.settings import PlantSettings

ROBOT_FILE = "vgt7.xml"
SCENE_FILE = "scene.xml"
#: Directory of the committed MJCF files, relative to the repository root (the working directory).
MJCF_DIR = Path("mjcf")

#: MuJoCo joints in qpos order, with the spec coordinate each one measures.
JOINT_NAMES = (
    "alpha1", "s1", "A11_1", "gamma1", "v1", "beta1", "p1",
    "alpha2", "s2", "A11_2", "gamma2", "v2", "beta2", "p2", "psi3",
)
ACTUATED_JOINTS = ("s1", "v1", "p1", "s2", "v2", "p2", "psi3")
EQUALITY_NAMES = ("loop1_v", "loop1_p", "loop2_v", "loop2_p")
#: (site1, site2) of each connect, in EQUALITY_NAMES order.
EQUALITY_SITES = (("B11_1_v", "B11_1_platform"), ("B11_1_p", "B11_1_platform"),
                  ("B11_2_v", "B11_2_platform"), ("B11_2_p", "B11_2_platform"))
CAMERAS = ("front", "side", "top", "follow")
LEG_BODIES = tuple(f"m{m}_{leg}_{part}" for m in (1, 2) for leg in "svp" for part in ("cylinder", "rod"))


def _f(x: float) -> str:
    """Shortest exact text of a float."""
    x = float(x)
    if x == 0.0:
        return "0"
    return repr(x)


def _v(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _quat_axis(axis: str, angle: float) -> str:
    c, s = math.cos(angle / 2), math.sin(angle / 2)
    vec = {"x": (s, 0.0, 0.0), "y": (0.0, s, 0.0), "z": (0.0, 0.0, s)}[axis]
    return _v(c, *vec)


#: A drive's joint attributes that make the screw's axial give (a spring joint of its own), not attributes of the
#: actuated joint: ``screw_stiffness`` [N/m] (0: rigid) and ``screw_damping`` [N s/m].
SCREW_ATTRIBUTES = ("screw_stiffness", "screw_damping")
#: The mass of a compliant leg's nut [kg]: the motor's own side is its drive's armature.
NUT_MASS = 1e-3


def qpos_from_coordinates(q: np.ndarray, passive: np.ndarray) -> np.ndarray:
    """MuJoCo qpos (15,) from actuated q (7,) and passive coordinates (8,), in JOINT_NAMES order."""
    a1, b1, g1, t1, a2, b2, g2, t2 = passive
    s1, v1, p1, s2, v2, p2, psi3 = q
    return np.array([a1, s1, t1 - a1, g1, v1, b1, p1, a2, s2, t2 - a2, g2, v2, b2, p2, psi3])


def _leg_inertia(params: Params, mass: float, module: int) -> str:
    """Diagonal inertia of a leg part: module-1 legs lie along +y of their frame, module-2 legs along -x."""
    it, ia = params.leg.transverse_inertia(mass), params.leg.axial_inertia(mass)
    return _v(it, ia, it) if module == 1 else _v(ia, it, it)




class _RobotWriter:
    """Writes ``vgt7.xml`` line by line; each part of the file is one method."""

    def __init__(self, params: Params, settings: PlantSettings, actuators: list[dict[str, str]] | None = None,
                 joints: list[dict[str, float]] | None = None) -> None:
        self.params, self.settings, self.actuators = params, settings, actuators
        self.drive = joints  # a drive's armature, frictionloss and added damping on the seven actuated joints
        self.lines: list[str] = []
        self.order: list[str] = []  # joints in the order written = MuJoCo's qpos order

    def w(self, text: str) -> None:
        self.lines.append(text)

    def _drive(self, j: int, damping: float) -> str:
        """The drive's attributes of actuated joint ``j`` (its ``damping`` added to the joint's own ``damping``)."""
        if self.drive is None or not self.drive[j]:
            return ""
        attrs = {k: v for k, v in self.drive[j].items() if k not in SCREW_ATTRIBUTES}
        if "damping" in attrs:
            attrs["damping"] = damping + attrs["damping"]
        out = "".join(f' {k}="{_f(v)}"' for k, v in attrs.items())
        if attrs.get("frictionloss"):  # dry friction as stiff as the loops: at rest below breakaway, not creeping
            s = self.settings
            out += f' solreffriction="{_v(s.eq_timeconst, s.eq_dampratio)}"'
        return out

    def joint(self, text: str, name: str) -> None:
        self.order.append(name)
        self.w(text)

    def inertial(self, com, mass, *, full=None, diag=None, indent=0) -> None:
        pad = " " * indent
        if full is not None:
            self.w(f'{pad}<inertial pos="{_v(*com)}" mass="{_f(mass)}" fullinertia="{_v(*full)}"/>')
        else:
            self.w(f'{pad}<inertial pos="{_v(*com)}" mass="{_f(mass)}" diaginertia="{diag}"/>')

    def header(self) -> None:
        w, params, settings = self.w, self.params, self.settings
        w("<!-- VGT-7 hybrid redundant manipulator: two planar VGT modules with orthogonal planes and a")
        w("     twist joint (Ibrahim-style switching-control paper). GENERATED by `vgt7sim mjcf` from")
        w("     vgt7sim.Params and vgt7sim.PlantSettings: do not edit by hand; a test checks it is current.")
        w("     Written in the assembled home pose, so qpos0 is assembled and every joint value is the")
        w("     spec's coordinate (slides: leg length [m]; hinges: absolute in-plane angle [rad], except")
        w("     A11_m = theta_m - alpha_m). -->")
        w('<mujoco model="vgt7">')
        w('  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>')
        integ = {"euler": "Euler", "rk4": "RK4"}.get(settings.integrator, settings.integrator)
        solver = {"newton": "Newton", "cg": "CG", "pgs": "PGS"}[settings.solver]
        w(f'  <option timestep="{_f(settings.timestep)}" integrator="{integ}" solver="{solver}"'
          f' tolerance="{_f(settings.tolerance)}" iterations="{settings.iterations}" gravity="0 0 {_f(-params.gravity)}">')
        w('    <!-- A diverging simulation must stop with an error, not be silently reset. -->')
        w('    <flag autoreset="disable"/>')
        w("  </option>")
        w("")

    def defaults(self) -> None:
        w, params, settings = self.w, self.params, self.settings
        w("  <default>")
        w('    <default class="vgt7">')
        w('      <geom contype="0" conaffinity="0" group="2"/>')
        w('      <site group="4" size="0.004"/>')
        w(f'      <equality solref="{_v(settings.eq_timeconst, settings.eq_dampratio)}" solimp="{_v(*settings.eq_solimp)}"/>')
        w('      <default class="pivot1">')
        w('        <!-- passive pin of module 1: about u1 (normal of the u2-u3 plane) -->')
        w('        <joint type="hinge" axis="1 0 0" damping="0"/>')
        w("      </default>")
        w('      <default class="pivot2">')
        w('        <!-- passive pin of module 2: about u2(1) (normal of the u1-u3 plane of {1}) -->')
        w('        <joint type="hinge" axis="0 1 0" damping="0"/>')
        w("      </default>")
        w('      <default class="leg">')
        w(f'        <!-- actuated prismatic leg: viscous friction c = {_f(params.friction)} N s/m (paper appendix) -->')
        w(f'        <joint type="slide" damping="{_f(params.friction)}" armature="0"/>')
        w('        <default class="cylinder">')
        w('          <geom type="capsule" size="0.012" rgba="0.35 0.38 0.45 1"/>')
        w("        </default>")
        w('        <default class="rod">')
        w('          <geom type="capsule" size="0.007" rgba="0.80 0.80 0.82 1"/>')
        w("        </default>")
        w("      </default>")
        w('      <default class="platform">')
        w('        <geom type="box" rgba="0.20 0.45 0.75 1"/>')
        w("      </default>")
        w("    </default>")
        w("  </default>")
        w("")

    def module(self, m: int, parent_indent: int) -> None:
        """Module m's three legs; the platform (and what stands on it) hangs on leg s's rod."""
        mod = self.params.module(m)
        s, v, p = self.params.q_home[3 * (m - 1): 3 * m]
        ang = module_angles(s, v, p, mod.b, mod.d, index=m)
        alpha, beta, gamma, theta = (float(x) for x in (ang.alpha, ang.beta, ang.gamma, ang.theta))
        pad = " " * parent_indent
        plane = "u2-u3 plane of {0}" if m == 1 else "u1-u3 plane of {1}, mirrored: h = -u1(1)"
        self.w(f"{pad}<!-- ===== VGT module {m} ({plane}); b = {_f(mod.b)} m, d = {_f(mod.d)} m ===== -->")
        for name, pivot, angle, length in (("s", -mod.b, alpha, s), ("v", mod.b, gamma, v), ("p", -mod.b, beta, p)):
            inner = self.leg(m, name, pivot, angle, length, parent_indent)
            if name == "s":
                self.platform(m, theta - alpha, parent_indent)
            else:
                self.w(f'{pad}    <site name="B11_{m}_{name}"/>')
            for _ in range(inner):
                self.w(f"{pad}  </body>")
            self.w(f"{pad}</body>")

    def leg(self, m: int, name: str, pivot: float, angle: float, length: float, parent_indent: int) -> int:
        """Opens the cylinder body (hinge at the base pivot) and the rod body (the actuated slide); with a screw's
        compliance, the nut on the actuated slide and the rod on the screw's spring inside it. Returns the bodies
        opened inside the cylinder (1, or 2 with the nut)."""
        pad, leg, params = " " * parent_indent, self.params.leg, self.params
        axis = "x" if m == 1 else "y"
        leg_dir = (0.0, 1.0, 0.0) if m == 1 else (-1.0, 0.0, 0.0)  # leg axis in the leg body's own frame
        at = (0.0, pivot, 0.0) if m == 1 else (-pivot, 0.0, 0.0)  # base pivot, in the parent frame

        def along(r: float) -> tuple[float, ...]:
            return tuple(r * c for c in leg_dir)

        joint_angle = {"s": "alpha", "v": "gamma", "p": "beta"}[name] + str(m)
        self.w(f'{pad}<body name="m{m}_{name}_cylinder" pos="{_v(*at)}" quat="{_quat_axis(axis, angle)}">')
        self.joint(f'{pad}  <joint name="{joint_angle}" class="pivot{m}" ref="{_f(angle)}"/>', joint_angle)
        self.inertial(along(leg.cylinder_com), leg.cylinder_mass,
                      diag=_leg_inertia(params, leg.cylinder_mass, m), indent=parent_indent + 2)
        self.w(f'{pad}  <geom class="cylinder" fromto="0 0 0 {_v(*along(leg.length))}"/>')
        j = ACTUATED_JOINTS.index(f"{name}{m}")
        screw = {} if self.drive is None or not self.drive[j] else self.drive[j]
        compliant = screw.get("screw_stiffness", 0.0) > 0
        self.w(f'{pad}  <body name="m{m}_{name}_{"nut" if compliant else "rod"}" pos="{_v(*along(length))}">')
        self.joint(f'{pad}    <joint name="{name}{m}" class="leg" axis="{_v(*leg_dir)}" ref="{_f(length)}" '
                   f'range="{_v(params.q_min[j], params.q_max[j])}"{self._drive(j, params.friction)}/>', f"{name}{m}")
        if compliant:  # the screw's axial give: the rod on a spring joint of its own inside the motor's nut
            self.inertial((0.0, 0.0, 0.0), NUT_MASS, diag=_v(1e-9, 1e-9, 1e-9), indent=parent_indent + 4)
            self.w(f'{pad}    <body name="m{m}_{name}_rod">')
            self.joint(f'{pad}      <joint name="{name}{m}_screw" type="slide" axis="{_v(*leg_dir)}" '
                       f'stiffness="{_f(screw["screw_stiffness"])}" damping="{_f(screw.get("screw_damping", 0.0))}"/>',
                       f"{name}{m}_screw")
        self.inertial(along(-leg.rod_com_from_end), leg.rod_mass,
                      diag=_leg_inertia(params, leg.rod_mass, m), indent=parent_indent + 4)
        self.w(f'{pad}    <geom class="rod" fromto="0 0 0 {_v(*along(-leg.length))}"/>')
        return 2 if compliant else 1

    def platform(self, m: int, rel: float, parent_indent: int) -> None:
        """Platform m on leg s's rod (hinge A11 at relative angle ``rel`` = theta - alpha), and what it carries."""
        pad, d = " " * parent_indent, self.params.module(m).d
        axis = "x" if m == 1 else "y"
        # platform centre from A11, in the rod frame: Rot(rel) * (d along the platform)
        plat_dir = (0.0, d, 0.0) if m == 1 else (-d, 0.0, 0.0)
        c, sn = math.cos(rel), math.sin(rel)
        if m == 1:
            rot = np.array([[1, 0, 0], [0, c, -sn], [0, sn, c]])
        else:
            rot = np.array([[c, 0, sn], [0, 1, 0], [-sn, 0, c]])
        centre = la.matmul(rot, np.array(plat_dir, dtype=float))
        body = self.params.platform1 if m == 1 else self.params.platform2
        self.w(f'{pad}    <!-- platform {m}: frame {{{m}}} at its centre O{m}; hinge at A11 -->')
        self.w(f'{pad}    <body name="platform{m}" pos="{_v(*centre)}" quat="{_quat_axis(axis, rel)}">')
        self.joint(f'{pad}      <joint name="A11_{m}" class="pivot{m}" pos="{_v(*(-np.array(plat_dir)))}" '
                   f'ref="{_f(rel)}"/>', f"A11_{m}")
        self.inertial(body.com, body.mass, full=body.inertia, indent=parent_indent + 6)
        half = (0.02, d, 0.008) if m == 1 else (d, 0.02, 0.008)
        self.w(f'{pad}      <geom class="platform" size="{_v(*half)}"/>')
        self.w(f'{pad}      <site name="B11_{m}_platform" pos="{_v(*plat_dir)}"/>')
        if m == 1:
            self.module(2, parent_indent + 6)
        else:
            self.end_effector(parent_indent + 6)
        self.w(f"{pad}    </body>")

    def end_effector(self, indent: int) -> None:
        pad, params, ee = " " * indent, self.params, self.params.end_effector_total()
        self.w(f'{pad}<!-- twist joint and end-effector: frame {{3}} = {{2}} turned by psi3 about u3(2) -->')
        self.w(f'{pad}<body name="end_effector">')
        drive = self._drive(6, 0.0)
        self.joint(f'{pad}  <joint name="psi3" type="hinge" axis="0 0 1" ref="0" range="{_v(params.q_min[6], params.q_max[6])}" '
                   f'{"" if "damping" in drive else "damping=" + chr(34) + "0" + chr(34)}{drive}/>', "psi3")
        self.inertial(ee.com, ee.mass, full=ee.inertia, indent=indent + 2)
        self.w(f'{pad}  <geom name="twist_housing" type="cylinder" size="0.025 0.02" pos="0 0 0.028" rgba="0.85 0.45 0.15 1"/>')
        self.w(f'{pad}  <geom name="tool" type="capsule" fromto="0 0 0.048 0 0 {_f(params.h1 - 0.004)}" size="0.004" rgba="0.9 0.9 0.9 1"/>')
        self.w(f'{pad}  <geom name="tool_marker" type="box" size="0.012 0.003 0.003" pos="0.012 0 0.06" rgba="0.85 0.15 0.15 1"/>')
        self.w(f'{pad}  <site name="tip" pos="0 0 {_f(params.h1)}" size="0.006" group="3" rgba="1 0.2 0.2 1"/>')
        self.w(f"{pad}</body>")

    def worldbody(self) -> None:
        params = self.params
        self.w("  <worldbody>")
        self.w('    <body name="base" childclass="vgt7">')
        self.w(f'      <geom name="base_plate" type="box" pos="0 0 -0.01" size="{_v(params.module2.b + 0.04, params.module1.b + 0.04, 0.01)}" rgba="0.25 0.25 0.25 1"/>')
        self.module(1, 6)
        self.w("    </body>")
        self.w("  </worldbody>")
        self.w("")

    def closing(self) -> None:
        """Equalities, actuators, sensors and the home keyframe."""
        w = self.w
        w("  <equality>")
        w("    <!-- each planar loop is closed at B11 (pin joint of platform, leg v and leg p) -->")
        for name, (s1, s2) in zip(EQUALITY_NAMES, EQUALITY_SITES, strict=True):
            w(f'    <connect name="{name}" class="vgt7" site1="{s1}" site2="{s2}"/>')
        w("  </equality>")
        w("")
        w("  <actuator>")
        if self.actuators is None:
            w("    <!-- force [N] on the six legs, torque [N m] on the twist; no limits (the controller decides) -->")
            for name in ACTUATED_JOINTS:
                w(f'    <motor name="{name}" joint="{name}" gear="1"/>')
        else:
            w("    <!-- force [N] on the six legs, torque [N m] on the twist, through the hardware's drives (limits, lag) -->")
            for name, attrs in zip(ACTUATED_JOINTS, self.actuators, strict=True):
                extra = "".join(f' {k}="{v}"' for k, v in attrs.items())
                w(f'    <general name="{name}" joint="{name}" gear="1"{extra}/>')
        w("  </actuator>")
        w("")
        w("  <sensor>")
        for name in ACTUATED_JOINTS:
            w(f'    <jointpos name="{name}_pos" joint="{name}"/>')
        for name in ACTUATED_JOINTS:
            w(f'    <jointvel name="{name}_vel" joint="{name}"/>')
        w('    <framepos name="tip_pos" objtype="site" objname="tip"/>')
        w('    <framequat name="tip_quat" objtype="site" objname="tip"/>')
        w("  </sensor>")
        w("")
        w("  <keyframe>")
        w("    <!-- mid-range of every limit, exactly assembled (equals qpos0) -->")
        values = dict(zip(JOINT_NAMES, qpos_from_coordinates(self.params.q_home, _home_passive(self.params)), strict=True))
        w(f'    <key name="home" qpos="{_v(*(values.get(n, 0.0) for n in self.order))}"/>')
        w("  </keyframe>")
        w("</mujoco>")


def robot_xml(params: Params | None = None, settings: PlantSettings | None = None,
              actuators: list[dict[str, str]] | None = None, joints: list[dict[str, float]] | None = None) -> str:
    """Text of ``vgt7.xml`` for the given parameters and plant settings.

    Args:
        actuators: MJCF attributes of the seven actuators, from a hardware profile's drives
            (:meth:`~vgt7sim.hardware.profile.Hardware.mjcf_attributes`: ``forcerange``, ``dyntype`` ...); None: plain
            unlimited motors (the ideal hardware).
        joints: a drive's attributes of the seven actuated joints (:meth:`~vgt7sim.hardware.profile.Hardware.
            mjcf_joint_attributes`: ``armature`` [kg, kg m^2], ``frictionloss`` [N, N m], ``damping`` added to the
            joint's own [N s/m, N m s/rad]); None: none.
    """
    if joints is not None and (len(joints) != len(ACTUATED_JOINTS) or any(set(a) - JOINT_ATTRIBUTES for a in joints)):
        raise ValueError(f"joints must give {len(ACTUATED_JOINTS)} dicts of {sorted(JOINT_ATTRIBUTES)}, got {joints!r}")
    if actuators is not None and len(actuators) != len(ACTUATED_JOINTS):
        raise ValueError(f"actuators must give the attributes of {len(ACTUATED_JOINTS)} actuators, got {len(actuators)}")
    writer = _RobotWriter(params or Params.nominal(), settings or PlantSettings(), actuators, joints)
    writer.header()
    writer.defaults()
    writer.worldbody()
    writer.closing()
    return "\n".join(writer.lines) + "\n"


def _home_passive(params: Params) -> np.ndarray:
    home = params.q_home
    out = []
    for m in (1, 2):
        mod = params.module(m)
        ang = module_angles(*home[3 * (m - 1): 3 * m], mod.b, mod.d, index=m)
        out += [ang.alpha, ang.beta, ang.gamma, ang.theta]
    return np.array([float(x) for x in out])


def scene_xml() -> str:
    """Text of ``scene.xml``: floor, light, cameras; includes ``vgt7.xml``."""
    return f"""<!-- Scene of the VGT-7: floor, lights, named cameras. GENERATED by `vgt7sim mjcf`. -->
<mujoco model="vgt7 scene">
  <include file="{ROBOT_FILE}"/>

  <statistic center="0 0 0.35" extent="0.8"/>

  <visual>
    <global offwidth="1920" offheight="1080" azimuth="150" elevation="-20"/>
    <headlight diffuse="0.35 0.35 0.35" ambient="0.25 0.25 0.25" specular="0 0 0"/>
    <quality shadowsize="4096"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.95 0.96 0.98" rgb2="0.75 0.80 0.88" width="512" height="512"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.70 0.71 0.73" rgb2="0.60 0.61 0.64" width="300" height="300"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.6 -0.6 1.6" dir="-0.4 0.4 -1" diffuse="0.5 0.5 0.5" directional="false" castshadow="true"/>
    <geom name="floor" type="plane" size="2 2 0.05" pos="0 0 -0.02" material="floor"/>
    <!-- camera presets (vgt7sim render --camera NAME) -->
    <camera name="front" pos="1.3 0 0.43" xyaxes="0 1 0 -0.08 0 1" fovy="36"/>
    <camera name="side" pos="0 -1.5 0.40" xyaxes="1 0 0 0 0.08 1" fovy="36"/>
    <camera name="top" pos="0 0 1.45" xyaxes="1 0 0 0 1 0" fovy="36"/>
    <!-- stays in place and turns to keep the end-effector in the middle of the picture -->
    <camera name="follow" pos="0.42 -0.42 0.95" mode="targetbody" target="end_effector" fovy="30"/>
  </worldbody>
</mujoco>
"""


def write_mjcf(directory: Path | str = MJCF_DIR, params: Params | None = None,
               settings: PlantSettings | None = None) -> list[Path]:
    """Write ``vgt7.xml`` and ``scene.xml`` into ``directory`` and return their paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = [directory / ROBOT_FILE, directory / SCENE_FILE]
    atomic_write_text(paths[0], robot_xml(params, settings))
    atomic_write_text(paths[1], scene_xml())
    return paths


def load_model(params: Params | None = None, settings: PlantSettings | None = None,
               actuators: list[dict[str, str]] | None = None, joints: list[dict[str, float]] | None = None):
    """Compile the scene in memory for the given (possibly perturbed) parameters (and the hardware's drives).

    Returns:
        A ``mujoco.MjModel`` of ``scene.xml`` with ``vgt7.xml`` generated from ``params``.
    """
    assets = {ROBOT_FILE: robot_xml(params, settings, actuators, joints).encode()}
    return mujoco.MjModel.from_xml_string(scene_xml(), assets)
