"""Physics mode: the Khepera as a pybullet multibody with two velocity-controlled wheel joints (for validating the kinematic mode)."""
from __future__ import annotations

import math
import os
import tempfile

from ._pybullet import pybullet as p

from . import khepera as K
from .measures import Measures
from .world import GROUP_EDGE, GROUP_FLOOR, GROUP_ROBOT, GROUP_SOLIDS, MM, StaticWorld

# Physics step (s). At 30 ms the 70 g robot bounces on its wheels and casters;
# 5 ms (2 steps per 10 ms tick) rolls smoothly (axle height steady to 0.06 mm).
DEFAULT_DT_S = 0.005
# Bullet's URDF importer gives convex shapes a 1 mm collision margin (the
# wheel's contact surface lies 1 mm outside its cylinder), which makes a
# 7.64 mm wheel roll like an 8.64 mm one, 13 % too far; the URDF's cylinder is
# made that much smaller so that the rolling radius is the real one.
URDF_COLLISION_MARGIN_MM = 1.0
# Against the walls' meshes the body's cylinder (a convex hull once imported) touches
# two margins outside its radius (measured with getClosestPoints; see the tests).
CHASSIS_MARGINS = 2.0
WHEEL_WIDTH_MM = 2.0
# Chassis clearance above the floor and the two frictionless sliders under it.
CHASSIS_CLEARANCE_MM = 3.0
CASTER_RADIUS_MM = 1.5
CASTER_OFFSET_MM = 18.0
WHEEL_MASS_KG = 0.003
# Enough torque for the wheels to hold the commanded speed (the Khepera's PID
# saturates against a wall: the wheels then slip or stall).
WHEEL_MAX_TORQUE_NM = 0.02
WHEEL_FRICTION = 1.0
# Few solver iterations suffice for one small robot on a floor.
PHYSICS_SOLVER_ITERATIONS = 10


def khepera_urdf(spec: K.RobotSpec, margin_mm: float = URDF_COLLISION_MARGIN_MM) -> str:
    """The robot's URDF text (metres): a cylinder body, two wheels, two sliders."""
    # the body's convex hull meets walls CHASSIS_MARGINS margins further out (measured:
    # 2 mm with Bullet's 1 mm margin), so it is made that much smaller
    R = (spec.body_radius_mm - CHASSIS_MARGINS * margin_mm) * MM
    r_col = (spec.wheel_radius_mm - margin_mm) * MM
    h = (spec.body_height_mm - CHASSIS_CLEARANCE_MM) * MM
    zc = (CHASSIS_CLEARANCE_MM * MM + h / 2) - spec.wheel_radius_mm * MM  # chassis centre relative to axle
    half_base = spec.wheel_base_mm / 2 * MM
    m_body = K.BODY_MASS_KG - 2 * WHEEL_MASS_KG
    cz = (CASTER_RADIUS_MM - spec.wheel_radius_mm) * MM
    ww = WHEEL_WIDTH_MM * MM

    def wheel(name, y):
        return f"""
  <link name="{name}">
    <inertial><origin xyz="0 0 0"/><mass value="{WHEEL_MASS_KG}"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
    <collision><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="{r_col}" length="{ww}"/></geometry></collision>
  </link>
  <joint name="{name}_joint" type="continuous">
    <parent link="body"/><child link="{name}"/><origin xyz="0 {y} 0"/><axis xyz="0 1 0"/>
  </joint>"""

    def caster(name, x):
        return f"""
  <link name="{name}">
    <inertial><origin xyz="0 0 0"/><mass value="0.0005"/>
      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/></inertial>
    <collision><geometry><sphere radius="{CASTER_RADIUS_MM * MM - margin_mm * MM * 0}"/></geometry></collision>
  </link>
  <joint name="{name}_joint" type="fixed">
    <parent link="body"/><child link="{name}"/><origin xyz="{x} 0 {cz}"/>
  </joint>"""

    return f"""<?xml version="1.0"?>
<robot name="khepera1">
  <link name="body">
    <inertial><origin xyz="0 0 {zc}"/><mass value="{m_body}"/>
      <inertia ixx="{m_body * (3 * R * R + h * h) / 12}" ixy="0" ixz="0" iyy="{m_body * (3 * R * R + h * h) / 12}" iyz="0" izz="{m_body * R * R / 2}"/></inertial>
    <collision><origin xyz="0 0 {zc}"/><geometry><cylinder radius="{R}" length="{h}"/></geometry></collision>
  </link>{wheel("wheel_left", half_base)}{wheel("wheel_right", -half_base)}{caster("caster_front", CASTER_OFFSET_MM * MM)}{caster("caster_rear", -CASTER_OFFSET_MM * MM)}
</robot>
"""


class PhysicsRobot:
    """The robot body in a `StaticWorld`'s client; ticks of 10 ms made of physics steps."""

    def __init__(self, world: StaticWorld, spec: K.RobotSpec, dt: float | None = None,
                 margin_compensation_mm: float = URDF_COLLISION_MARGIN_MM):
        self.world = world
        self.spec = spec
        self.dt = DEFAULT_DT_S if dt is None else float(dt)
        n = spec.tick_s / self.dt
        if self.dt <= 0 or abs(n - round(n)) > 1e-9:
            raise ValueError(f"physics_dt must divide the {spec.tick_s} s tick, got {dt}")
        self.substeps = int(round(n))
        c = world.client
        c.setGravity(0, 0, -9.81)
        c.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0, numSolverIterations=PHYSICS_SOLVER_ITERATIONS)
        self._urdf = khepera_urdf(spec, margin_compensation_mm)
        self.body = -1
        self.rebuild()
        self.enc_f = [0.0, 0.0]
        self.enc_l = self.enc_r = 0
        self.speed_l = self.speed_r = 0
        self._angles = [0.0, 0.0]
        self.x = self.y = self.th = 0.0
        self.in_contact = False
        self.exact_checks = 0  # (the kinematic robot's overlap tests; none here)

    def rebuild(self):
        """(Re)load the robot body: a fresh body has no contact history, so that a
        reset replays exactly."""
        c = self.world.client
        if self.body >= 0:
            c.removeBody(self.body)
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "khepera1.urdf")
            with open(path, "w") as f:
                f.write(self._urdf)
            self.body = c.loadURDF(path, basePosition=[0, 0, self.spec.wheel_radius_mm * MM])
        self.joints = [0, 1]  # wheel_left, wheel_right (URDF order)
        for link in range(-1, 4):
            c.setCollisionFilterGroupMask(self.body, link, GROUP_ROBOT, GROUP_SOLIDS | GROUP_FLOOR | GROUP_EDGE)
        for j in self.joints:
            c.changeDynamics(self.body, j, lateralFriction=WHEEL_FRICTION)
            c.setJointMotorControl2(self.body, j, p.VELOCITY_CONTROL, targetVelocity=0, force=WHEEL_MAX_TORQUE_NM)
        for link in (-1, 2, 3):
            c.changeDynamics(self.body, link, lateralFriction=0.0, rollingFriction=0.0, spinningFriction=0.0)
        c.changeDynamics(self.world.floor, -1, lateralFriction=1.0)

    def reset_counters(self):
        self.enc_f = [0.0, 0.0]
        self.enc_l = self.enc_r = 0
        self.speed_l = self.speed_r = 0

    def place(self, x, y, th):
        c = self.world.client
        c.resetBasePositionAndOrientation(self.body, [x * MM, y * MM, self.spec.wheel_radius_mm * MM],
                                          p.getQuaternionFromEuler([0, 0, th]))
        c.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0])
        for j in self.joints:
            c.resetJointState(self.body, j, 0.0, 0.0)
        self._angles = [0.0, 0.0]
        self.x, self.y, self.th = x, y, th
        self.in_contact = False

    def forget(self):
        """The solids changed: nothing cached here (the body meets the new ones)."""

    def note_clearance(self, d_mm: float):
        """(The kinematic robot's overlap-test cache; nothing to note here.)"""

    def run(self, cl: int, cr: int, slip_l: float, slip_r: float, n_ticks: int, measures: Measures):
        """n_ticks ticks at wheel speeds (cl, cr) units, each counted in `measures` (the
        wheels' slip comes from the contact model itself: `slip_l`, `slip_r` are unused)."""
        self.set_speeds(cl, cr)
        arena = self.world.arena
        dark = bool(arena.dark_areas)
        x, y = self.x, self.y
        for k in range(n_ticks):
            # the measured speed is the last tick's: read the encoders before and after it
            contact = self.tick(read_encoders=k >= n_ticks - 2, read_pose=True)
            measures.tick(self.x, self.y, math.hypot(self.x - x, self.y - y), contact,
                          dark and arena.in_dark(self.x, self.y))
            x, y = self.x, self.y
            self.in_contact = contact

    def set_speeds(self, cl: int, cr: int):
        """Command the wheels (units); the velocity motors hold it like the Khepera's 10 ms PID."""
        r = self.spec.wheel_radius_mm
        self.world.client.setJointMotorControlArray(
            self.body, self.joints, p.VELOCITY_CONTROL, targetVelocities=[v * K.SPEED_UNIT_MM_S / r for v in (cl, cr)],
            forces=[WHEEL_MAX_TORQUE_NM] * 2)

    def tick(self, read_encoders: bool = True, read_pose: bool = True) -> bool:
        """One 10 ms tick; returns whether the body touches a solid. Encoders and pose are
        read only when asked (they are needed at the end of a step, the pose every tick
        only where there are dark areas to time)."""
        c = self.world.client
        for _ in range(self.substeps):
            c.stepSimulation()
        if read_encoders:
            self.read_encoders()
        if read_pose:
            self.read_pose()
        # touching a solid or the floor's edge
        return (self.world.body >= 0 and len(c.getContactPoints(bodyA=self.body, bodyB=self.world.body)) > 0) \
            or len(c.getContactPoints(bodyA=self.body, bodyB=self.world.edge)) > 0

    def read_encoders(self):
        states = self.world.client.getJointStates(self.body, self.joints)
        ppr = self.spec.wheel_radius_mm / self.spec.mm_per_pulse  # pulses per radian
        old = (self.enc_l, self.enc_r)
        for i, s in enumerate(states):
            self.enc_f[i] += (s[0] - self._angles[i]) * ppr
            self._angles[i] = s[0]
        self.enc_l, self.enc_r = int(round(self.enc_f[0])), int(round(self.enc_f[1]))
        self.speed_l, self.speed_r = self.enc_l - old[0], self.enc_r - old[1]

    def read_pose(self):
        pos, orn = self.world.client.getBasePositionAndOrientation(self.body)
        self.x, self.y = pos[0] / MM, pos[1] / MM
        self.th = p.getEulerFromQuaternion(orn)[2]

    def get_state(self) -> dict:
        c = self.world.client
        pos, orn = c.getBasePositionAndOrientation(self.body)
        lin, ang = c.getBaseVelocity(self.body)
        js = c.getJointStates(self.body, self.joints)
        return {"pos": list(pos), "orn": list(orn), "lin": list(lin), "ang": list(ang),
                "joints": [[s[0], s[1]] for s in js], "enc_f": list(self.enc_f),
                "speeds": [self.speed_l, self.speed_r]}

    def set_state(self, st: dict):
        c = self.world.client
        c.resetBasePositionAndOrientation(self.body, st["pos"], st["orn"])
        c.resetBaseVelocity(self.body, st["lin"], st["ang"])
        for j, (a, v) in zip(self.joints, st["joints"]):
            c.resetJointState(self.body, j, a, v)
        self._angles = [a for a, _ in st["joints"]]
        self.enc_f = list(st["enc_f"])
        self.enc_l, self.enc_r = int(round(self.enc_f[0])), int(round(self.enc_f[1]))
        self.speed_l, self.speed_r = st["speeds"]
        self.x, self.y = st["pos"][0] / MM, st["pos"][1] / MM
        self.th = p.getEulerFromQuaternion(st["orn"])[2]
