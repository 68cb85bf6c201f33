"""Generate the cart models and their room: the two-wheeled cart with a 3-DOF arm carrying the camera (§5.3).

Run: ``.venv/bin/python models/make_cart.py`` (the outputs are committed; rerun only to regenerate). It writes

- ``models/cart/cart.xml``: the **kinematic base** (``[cart] base = "kinematic"``), the reference model whose
  Pinocchio kinematics the controller uses for both bases;
- ``models/cart/cart_wheels.xml``: the **wheeled base** (``base = "wheels"``, the default): the chassis a free
  body on the floor, two driven wheels, a frictionless caster ball;
- ``models/scenes/cart_room.xml`` / ``cart_room_wheels.xml``: the room (floor, walls A and B, skirting
  boards) holding the one or the other.

:func:`cart_mjcf` also builds variants (e.g. the arm mounted on the wheel-axle midpoint, for the rank test).

The kinematic model (STACK-NOTES.md, "Mobile base" and "Pinocchio 4.1"):

- a **kinematic base**: bodies ``base_x_link`` (slide ``base_x`` along world x), ``base_y_link`` (slide
  ``base_y`` along world y) and ``chassis`` (hinge ``base_yaw`` about the vertical), so that
  ``qpos = (x, y, phi, q1, q2, q3)``; the differential-drive (nonholonomic) constraint is imposed by the
  controller, which drives the base through ``(v, omega)`` only (``vservo_sim.robots.cart``). The wheels are
  drawn, not simulated;
- the arm's first joint ``q1`` (vertical axis, "pan") sits ``MOUNT[0]`` behind the wheel-axle midpoint:
  on the midpoint the camera Jacobian loses rank (4 instead of 5);
- ``q2`` (shoulder) and ``q3`` (elbow) turn about the horizontal axis ``-y`` of their link, so that
  ``q2 < 0`` lowers the arm; ``q1 = 0`` points the arm forward along the cart's heading, ``q1 = pi``
  backward; ``q2 = q3 = 0`` holds both links horizontal. The paper's initial ``q1 = pi, q2 = -pi/4,
  q3 = 0`` is then the arm stretched backward, 45 degrees down;
- the camera at the end of the forearm looks along it: a site ``camera`` in the vision frame (z along the
  forearm, x to the right, y down when ``q2 + q3 = 0``) and a MuJoCo ``<camera>`` at the same place rotated
  by ``diag(1, -1, -1)``;
- per joint a position actuator ``<joint>_pos`` (tracks the integrated command) and a velocity actuator
  ``<joint>_vel`` (tracks the command), ``gravcomp`` on the arm;
- a zero-pose root body ``cart_root`` (kinematic model only; Pinocchio 4.1 drops the pose of a first jointless
  body), body names different from joint names, sites on bodies that have joints.

The wheeled model has the same arm on a chassis with a ``<freejoint>`` (a top-level body, as MuJoCo requires):
wheels ``wheel_left`` / ``wheel_right`` (bodies and hinges of the same names, about the chassis' y axis, radius
``WHEEL_RADIUS``, ``WHEEL_TRACK`` apart; drawn as cylinders, touching the floor through a sphere ``<wheel>_tyre``
of the wheel's radius, so that each wheel has one contact point in its mid-plane), each driven by a velocity
actuator ``<wheel>_vel`` whose torque is bounded by ``WHEEL_TORQUE``, and a frictionless caster ball
(``condim = 1``) behind the axle. The chassis' centre of mass sits between the axle and the caster, so that the
cart stands on its three supports whichever way the arm points.

Contacts (both models): the robot's geoms have ``contype = 2, conaffinity = 0`` and the room's ``contype = 1``,
``conaffinity = 2`` (floor) or ``6`` (walls, boards), so the robot touches the room but never itself. In the
kinematic model the wheels and the caster have ``contype = 4``: they touch the walls but not the floor (the base
does not rest on it); in the wheeled model they are its only supports, and any other contact of the robot
with the room is a collision (``vservo_sim.sim.cart``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "cart" / "cart.xml"
OUT_WHEELS = HERE / "cart" / "cart_wheels.xml"
ROOM = {"kinematic": HERE / "scenes" / "cart_room.xml", "wheels": HERE / "scenes" / "cart_room_wheels.xml"}

#: Position of the arm's first joint (q1) in the chassis frame (m): behind the wheel-axle midpoint, on top.
MOUNT = (-0.2, 0.0, 0.3)
#: Height of the shoulder (q2) above q1's base (m): the mast.
MAST = 0.6
#: Upper arm (shoulder to elbow) and forearm (elbow to camera housing) lengths (m).
L2, L3 = 0.35, 0.25
#: Optical centre in front of the forearm's end (m).
CAMERA_OFFSET = 0.03
#: Default vertical field of view (deg); scenarios override it.
CAMERA_FOVY = 60.0
WHEEL_RADIUS, WHEEL_TRACK = 0.1, 0.5
#: Wheel half-width (m), mass (kg).
WHEEL_HALF_WIDTH, WHEEL_MASS = 0.025, 1.0
#: Bound on each wheel motor's torque (N m), and the gain of its velocity loop (N m per rad/s).
WHEEL_TORQUE, WHEEL_KV = 3.0, 20.0
#: Reflected inertia of each wheel's motor and gearbox (kg m^2): it keeps the torque-bounded velocity loop smooth.
WHEEL_ARMATURE = 0.05
#: Coulomb friction of the wheels on the floor (sliding, torsional, rolling).
WHEEL_FRICTION = (1.0, 0.005, 0.0001)
#: Bound on the arm joints' actuator torque on the wheeled base (N m; gravity is compensated): an unbounded
#: position servo jerks the arm so hard at a step in the command that the chassis rolls onto one wheel.
ARM_TORQUE_WHEELS = 10.0
#: The caster ball: radius (m) and its centre in the chassis frame (behind the axle, on the floor, under the
#: chassis box so that it never sticks out of it).
CASTER_RADIUS = 0.05
CASTER_POS = (-0.25, 0.0, 0.05)
#: The chassis' centre of mass in the wheeled model: between the axle and the caster.
CHASSIS_COM_WHEELS = (-0.12, 0.0, 0.2)
#: Limits on (v [m/s], omega [rad/s], q1dot, q2dot, q3dot [rad/s]), read by vservo_sim.robots.cart.
INPUT_LIMITS = (0.5, 1.0, 1.5, 1.5, 1.5)
#: Position / velocity actuator gains per joint.
GAINS = {
    "base_x": (20000.0, 2000.0),
    "base_y": (20000.0, 2000.0),
    "base_yaw": (10000.0, 1000.0),
    "q1": (6000.0, 600.0),
    "q2": (6000.0, 600.0),
    "q3": (6000.0, 600.0),
}


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> MuJoCo quaternion (w, x, y, z)."""
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    x = np.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0
    y = np.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0
    z = np.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0
    x = np.copysign(x, R[2, 1] - R[1, 2])
    y = np.copysign(y, R[0, 2] - R[2, 0])
    z = np.copysign(z, R[1, 0] - R[0, 1])
    return np.array([w, x, y, z])


def _fmt(v) -> str:
    return " ".join(f"{0.0 if abs(x) < 1e-12 else float(x):.12g}" for x in np.atleast_1d(v))


#: The vision frame on the forearm: z along the link (x_link), x = -y_link (right), y = -z_link (down).
R_LINK_CV = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
#: MuJoCo's camera frame (looks along -z, y up) on the forearm.
R_LINK_MJ = R_LINK_CV @ np.diag([1.0, -1.0, -1.0])


def _arm(mount, indent: str, torque: float | None = None) -> str:
    """The turret, the two links and the camera; ``torque`` bounds each joint's actuator torque (N m)."""
    lim = "" if torque is None else f' actuatorfrcrange="{-torque} {torque}"'
    q_cv = _fmt(_quat_from_matrix(R_LINK_CV))
    q_mj = _fmt(_quat_from_matrix(R_LINK_MJ))
    cam = L3 + CAMERA_OFFSET
    text = f"""<body name="turret" pos="{_fmt(mount)}" gravcomp="1">
  <inertial pos="0 0 {MAST / 2}" mass="2" diaginertia="0.06 0.06 0.005"/>
  <joint name="q1" type="hinge" axis="0 0 1" range="-6.3 6.3"{lim}/>
  <geom name="mast" type="cylinder" size="0.035 {MAST / 2}" pos="0 0 {MAST / 2}"/>
  <body name="upper_arm" pos="0 0 {MAST}" gravcomp="1">
    <inertial pos="{L2 / 2} 0 0" mass="1.5" diaginertia="0.002 0.016 0.016"/>
    <joint name="q2" type="hinge" axis="0 -1 0" range="-1.5 1.0"{lim}/>
    <geom name="upper_arm_link" type="capsule" size="0.03" fromto="0 0 0 {L2} 0 0"/>
    <body name="forearm" pos="{L2} 0 0" gravcomp="1">
      <inertial pos="{L3 / 2} 0 0" mass="1.0" diaginertia="0.001 0.006 0.006"/>
      <joint name="q3" type="hinge" axis="0 -1 0" range="-2.5 2.5"{lim}/>
      <geom name="forearm_link" type="capsule" size="0.025" fromto="0 0 0 {L3 - 0.03} 0 0"/>
      <geom name="camera_housing" type="box" size="0.015 0.03 0.025" pos="{L3 - 0.015} 0 0"
            material="cart_black"/>
      <site name="camera" pos="{cam} 0 0" quat="{q_cv}"/>
      <camera name="camera" pos="{cam} 0 0" quat="{q_mj}" fovy="{CAMERA_FOVY}"/>
    </body>
  </body>
</body>"""
    return "\n".join(indent + line for line in text.splitlines())


def _kinematic_base(mount) -> str:
    r, tr = WHEEL_RADIUS, WHEEL_TRACK / 2.0
    w = WHEEL_HALF_WIDTH
    return f"""    <body name="cart_root" childclass="cart">
      <body name="base_x_link">
        <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
        <joint name="base_x" type="slide" axis="1 0 0"/>
        <body name="base_y_link">
          <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
          <joint name="base_y" type="slide" axis="0 1 0"/>
          <body name="chassis">
            <inertial pos="0 0 0.2" mass="20" diaginertia="0.4 0.7 0.9"/>
            <joint name="base_yaw" type="hinge" axis="0 0 1"/>
            <geom name="chassis_box" type="box" size="0.3 0.2 0.1" pos="0 0 0.2" material="cart_blue"/>
            <geom name="wheel_left" type="cylinder" size="{r} {w}" pos="0 {tr} {r}"
                  quat="0.70710678118 0.70710678118 0 0" material="cart_black" contype="4"/>
            <geom name="wheel_right" type="cylinder" size="{r} {w}" pos="0 {-tr} {r}"
                  quat="0.70710678118 0.70710678118 0 0" material="cart_black" contype="4"/>
            <geom name="caster" type="sphere" size="{CASTER_RADIUS}" pos="{_fmt(CASTER_POS)}" material="cart_black"
                  contype="4"/>
            <site name="axle_midpoint" pos="0 0 {r}"/>
{_arm(mount, " " * 12)}
          </body>
        </body>
      </body>
    </body>"""


def _wheeled_base(mount) -> str:
    r, tr = WHEEL_RADIUS, WHEEL_TRACK / 2.0
    w, m = WHEEL_HALF_WIDTH, WHEEL_MASS
    i_axis, i_side = m * r * r / 2.0, m * (3 * r * r + 4 * w * w) / 12.0
    wheels = "\n".join(
        f"""        <body name="wheel_{side}" pos="0 {y} {r}">
          <inertial pos="0 0 0" mass="{m}" diaginertia="{i_side:.6g} {i_axis:.6g} {i_side:.6g}"/>
          <joint name="wheel_{side}" type="hinge" axis="0 1 0" armature="{WHEEL_ARMATURE}"/>
          <geom name="wheel_{side}" type="cylinder" size="{r} {w}" quat="0.70710678118 0.70710678118 0 0"
                material="cart_black" contype="0"/>
          <geom name="wheel_{side}_tyre" type="sphere" size="{r}" group="3" rgba="0 0 0 0"
                friction="{_fmt(WHEEL_FRICTION)}"/>
        </body>"""
        for side, y in (("left", tr), ("right", -tr))
    )
    return f"""    <body name="chassis" childclass="cart">
        <freejoint name="base_free"/>
        <inertial pos="{_fmt(CHASSIS_COM_WHEELS)}" mass="20" diaginertia="0.4 0.7 0.9"/>
        <geom name="chassis_box" type="box" size="0.3 0.2 0.1" pos="0 0 0.2" material="cart_blue"/>
        <geom name="caster" type="sphere" size="{CASTER_RADIUS}" pos="{_fmt(CASTER_POS)}" material="cart_black"
              condim="1" priority="1"/>
        <site name="axle_midpoint" pos="0 0 {r}"/>
{wheels}
{_arm(mount, " " * 8, ARM_TORQUE_WHEELS)}
    </body>"""


def cart_mjcf(mount=MOUNT, base: str = "kinematic") -> str:
    """The cart's MJCF text (``base`` ``"kinematic"`` or ``"wheels"``), the arm's first joint at ``mount``."""
    if base not in ("kinematic", "wheels"):
        raise ValueError(f"base must be kinematic or wheels, got {base!r}")
    gains = GAINS if base == "kinematic" else {j: g for j, g in GAINS.items() if not j.startswith("base_")}
    act = "\n".join(
        f'    <position name="{j}_pos" joint="{j}" kp="{kp}"/>\n    <velocity name="{j}_vel" joint="{j}" kv="{kv}"/>'
        for j, (kp, kv) in gains.items()
    )
    if base == "wheels":
        act = (
            "\n".join(
                f'    <velocity name="wheel_{side}_vel" joint="wheel_{side}" kv="{WHEEL_KV}"'
                f' forcerange="{-WHEEL_TORQUE} {WHEEL_TORQUE}"/>'
                for side in ("left", "right")
            )
            + "\n"
            + act
        )
    body = _kinematic_base(mount) if base == "kinematic" else _wheeled_base(mount)
    what = "a kinematic base (slide, slide, yaw hinge)" if base == "kinematic" else "a base rolling on its wheels"
    return f"""<!-- Generated by models/make_cart.py: do not edit.
     The two-wheeled cart with a 3-DOF arm (paper §5.3), {what}. -->
<mujoco model="cart">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <default class="cart">
      <geom contype="2" conaffinity="0" group="2" material="cart_grey"/>
      <joint damping="0" frictionloss="0" armature="0.1"/>
      <site size="0.005" group="4"/>
    </default>
  </default>
  <asset>
    <material name="cart_grey" rgba="0.55 0.57 0.60 1" specular="0" shininess="0"/>
    <material name="cart_blue" rgba="0.20 0.35 0.65 1" specular="0" shininess="0"/>
    <material name="cart_black" rgba="0.05 0.05 0.05 1" specular="0" shininess="0"/>
  </asset>
  <worldbody>
{body}
  </worldbody>
  <actuator>
{act}
  </actuator>
  <custom>
    <numeric name="cart_input_limit" data="{_fmt(INPUT_LIMITS)}"/>
  </custom>
</mujoco>
"""


#: The room: wall A is the plane y = 0, wall B the plane x = 0, both 1.6 m high and 8 m long, a skirting board
#: SKIRT_T thick and SKIRT_H high at the foot of each; each wall and the floor are bodies of their own under
#: ``target`` (so that a collision names the wall).
WALL_H, SKIRT_T, SKIRT_H = 1.6, 0.01, 0.1


def room_mjcf(base: str = "kinematic") -> str:
    """The room scene holding the cart of ``base`` (``models/scenes/cart_room[_wheels].xml``)."""
    robot = "cart.xml" if base == "kinematic" else "cart_wheels.xml"
    walls = 'contype="1" conaffinity="6"'
    floor = 'contype="1" conaffinity="2"'
    h, t, b = WALL_H / 2, SKIRT_T / 2, SKIRT_H / 2
    return f"""<!-- Generated by models/make_cart.py: do not edit.
     The cart of paper §5.3 ({base} base) in the corner of a room (vservo_sim.sim.cart; scenarios/wall_following.toml,
     scenarios/corner.toml, scenarios/wall_and_corner.toml). The world frame is the object frame (body "target", at
     the origin):
     - floor z = 0; wall A is the plane y = 0 (the room is y < 0), running along x; wall B is the plane
       x = 0 (the room is x < 0); they meet at the vertical corner edge x = y = 0;
     - skirting boards {SKIRT_T} m thick and {SKIRT_H} m high at the foot of both walls.
     Grey levels (flat: the materials are emissive and the lights add nothing): floor 0.45, boards 0.10,
     wall A 0.85, wall B 0.55, background 0. So the image edges are
     - the foot of board A on the floor: the line y = -{SKIRT_T}, z = 0 along x;
     - the top of board A against wall A: the line y = 0, z = {SKIRT_H} along x (the board's top face is dark too);
     - the corner edge between walls A and B: the segment x = y = 0, z from {SKIRT_H} (board top) to {WALL_H}
       (wall top).
     The room's geoms touch the robot's (contype 1; conaffinity 2 for the floor, 6 for the walls and boards; the
     robot's are contype 2, conaffinity 0, and 4 for the kinematic base's wheels and caster: walls only). -->
<mujoco model="cart_room">
  <include file="../cart/{robot}"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/>
    <quality shadowsize="0"/>
  </visual>
  <asset>
    <material name="room_floor" rgba="0.45 0.45 0.45 1" emission="1" specular="0" shininess="0"/>
    <material name="room_board" rgba="0.10 0.10 0.10 1" emission="1" specular="0" shininess="0"/>
    <material name="room_wall_a" rgba="0.85 0.85 0.85 1" emission="1" specular="0" shininess="0"/>
    <material name="room_wall_b" rgba="0.55 0.55 0.55 1" emission="1" specular="0" shininess="0"/>
  </asset>
  <worldbody>
    <light name="room_light" directional="true" pos="0 0 3" dir="0 0 -1" castshadow="false"
           diffuse="0.4 0.4 0.4" specular="0 0 0"/>
    <body name="target" pos="0 0 0">
      <body name="floor">
        <geom name="floor" type="plane" pos="-4 -4 0" size="6 6 0.1" material="room_floor" {floor}/>
      </body>
      <body name="wall_a">
        <geom name="wall_a" type="box" pos="-4 0.05 {h}" size="4 0.05 {h}" material="room_wall_a" {walls}/>
        <geom name="board_a" type="box" pos="-4 -{t} {b}" size="4 {t} {b}" material="room_board" {walls}/>
      </body>
      <body name="wall_b">
        <geom name="wall_b" type="box" pos="0.05 -4 {h}" size="0.05 4 {h}" material="room_wall_b" {walls}/>
        <geom name="board_b" type="box" pos="-{t} -4 {b}" size="{t} 4 {b}" material="room_board" {walls}/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def main() -> None:
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(cart_mjcf())
    OUT_WHEELS.write_text(cart_mjcf(base="wheels"))
    for base, path in ROOM.items():
        path.write_text(room_mjcf(base))


if __name__ == "__main__":
    main()
