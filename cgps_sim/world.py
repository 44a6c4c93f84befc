"""The pybullet world: one static body of walls and obstacles, and the geometry queries (rays, clearances) the robot needs."""
from __future__ import annotations

import functools
import math

import numpy as np
from ._pybullet import bullet_client, quiet_stdout
from ._pybullet import pybullet as p

from .arena import Arena, Solid

MM = 0.001  # pybullet works in metres, the rest of sim in mm
# Heights (mm) at which the kinematic robot's disc and its sensors meet the world.
COLLISION_Z_MM = 15.0
# Radius of the probe sphere used for point clearances (mm); subtracted back.
PROBE_RADIUS_MM = 0.01
# Collision groups: the arena's solids, the robot (physics mode), the floor.
# Sensor rays hit only the solids.
GROUP_SOLIDS, GROUP_ROBOT, GROUP_FLOOR, GROUP_EDGE = 1, 2, 4, 8
# The floor's edge, for the physics robot: blocks this thick and high just outside it.
EDGE_THICKNESS_MM, EDGE_HEIGHT_MM = 50.0, 50.0
RAY_MASK = GROUP_SOLIDS
# Clearance queries look this far (mm); beyond it they give a lower bound.
CLEARANCE_HORIZON_MM = 60.0


# A cylinder's outline as a polygon of this many sides (radius error +-r (1 - cos(pi/n)) / 2:
# 0.03 mm for a 30 mm post; more sides make distance queries near posts slower).
CYLINDER_SIDES = 48


def _prism(s) -> tuple[list, list]:
    """Vertices (m, in the solid's own frame centred at half height) and triangle indices
    of a solid's upright prism."""
    if s.shape == "box":
        hx, hy = s.size[0] / 2.0, s.size[1] / 2.0
        ring = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
    else:
        # vertices a little outside the circle, edges' midpoints a little inside: +-r (1 - cos(pi/n)) / 2
        rv = s.radius * 2.0 / (1.0 + math.cos(math.pi / CYLINDER_SIDES))
        ring = [(rv * math.cos(2 * math.pi * k / CYLINDER_SIDES), rv * math.sin(2 * math.pi * k / CYLINDER_SIDES))
                for k in range(CYLINDER_SIDES)]
    n = len(ring)
    hz = s.height / 2.0
    verts = [[x * MM, y * MM, -hz * MM] for x, y in ring] + [[x * MM, y * MM, hz * MM] for x, y in ring]
    tris = []
    for k in range(n):
        a, b = k, (k + 1) % n
        tris += [a, b, n + b, a, n + b, n + a]  # side, outward (counter-clockwise ring)
    for k in range(1, n - 1):
        tris += [0, k + 1, k, n, n + k, n + k + 1]  # bottom (facing down), top (facing up)
    return verts, tris


class StaticWorld:
    """One pybullet client holding the arena's solids as ONE fixed multi-link body
    (the first solid is the base, the others fixed links), plus a floor plane.

    Bodies and links are numbered so that a ray's (linkIndex + 1) indexes
    `arena.solids`; that gives each hit its reflectivity.
    """

    def __init__(self, arena: Arena, gui: bool = False):
        if gui:
            self.client = bullet_client.BulletClient(connection_mode=p.GUI)
        else:
            with quiet_stdout():
                self.client = bullet_client.BulletClient(connection_mode=p.DIRECT)
        self.gui = gui
        c = self.client
        # hot calls bound once (BulletClient builds a new partial on every attribute access)
        cid = c._client
        self.ray_test_batch = functools.partial(p.rayTestBatch, physicsClientId=cid, collisionFilterMask=RAY_MASK)
        self._closest_points = functools.partial(p.getClosestPoints, physicsClientId=cid)
        c.setPhysicsEngineParameter(enableFileCaching=0)
        self._probe = c.createCollisionShape(p.GEOM_SPHERE, radius=PROBE_RADIUS_MM * MM)
        plane = c.createCollisionShape(p.GEOM_PLANE)
        self.floor = c.createMultiBody(baseMass=0, baseCollisionShapeIndex=plane)
        c.setCollisionFilterGroupMask(self.floor, -1, GROUP_FLOOR, GROUP_ROBOT)
        if gui:
            c.changeVisualShape(self.floor, -1, rgbaColor=[0.05, 0.05, 0.05, 1])
        self.body = -1
        self.edge = -1
        self.arena = None
        # collision shapes by geometry, reused by every rebuild (pybullet cannot free a
        # shape a removed body used, so moving obstacles would otherwise pile them up)
        self._shapes: dict[tuple, int] = {}
        self.set_arena(arena)

    def close(self):
        try:
            self.client.disconnect()
        except Exception:  # already closed
            pass

    def set_arena(self, arena: Arena):
        """(Re)build the static body for `arena` (used on start, lift_to and move_obstacle)."""
        c = self.client
        if self.body >= 0:
            c.removeBody(self.body)
            self.body = -1
        if self.edge >= 0:
            c.removeBody(self.edge)
            self.edge = -1
        self.arena = arena
        if self.gui:  # the arena seen from straight above (cgps_sim.render.gui_camera)
            from .render import frame_gui
            frame_gui(self.client, arena)
        solids = arena.solids
        # bound on |mesh distance - exact 2D distance|: the posts' polygon error plus float
        # slack; exact-2D bounds shrunk by it never skip a test pybullet would fail
        r_max = max([s.radius for s in solids if s.shape == "cylinder"], default=0.0)
        self.mesh_tolerance_mm = r_max * (1.0 - math.cos(math.pi / CYLINDER_SIDES)) / 2.0 + 1e-3
        # indexed by a ray's solid index; the extra last entry (index -1) is "no hit"
        self.reflectivity_ext = np.array([s.reflectivity for s in solids] + [0.0])
        if solids:
            self.body = self._fixed_body(solids, GROUP_SOLIDS, GROUP_ROBOT | GROUP_SOLIDS)
        self._set_edge(arena.size)

    def _set_edge(self, size):
        """The floor's edge as four blocks just outside it, which only the physics robot
        meets (GROUP_EDGE: rays and the kinematic robot's clearance queries ignore them;
        the kinematic robot keeps to the floor by its own exact test)."""
        # rebuilt with the solids, so that the bodies keep their order (physics mode replays
        # a seeded reset exactly only if they do)
        W, H = size
        T, h = EDGE_THICKNESS_MM, EDGE_HEIGHT_MM
        blocks = [((W / 2, -T / 2), (W + 2 * T, T)), ((W / 2, H + T / 2), (W + 2 * T, T)),
                  ((-T / 2, H / 2), (T, H)), ((W + T / 2, H / 2), (T, H))]
        solids = [Solid(f"edge{k}", "wall", "box", c, sz, height=h) for k, (c, sz) in enumerate(blocks)]
        self.edge = self._fixed_body(solids, GROUP_EDGE, GROUP_ROBOT, visible=False)

    def _fixed_body(self, solids, group: int, mask: int, visible: bool = True) -> int:
        """One fixed multi-link body of the solids' prisms (the first solid the base, the
        others fixed links, numbered in order), in collision `group` meeting `mask`."""
        c = self.client
        cols, viss, poss, orns = [], [], [], []
        for s in solids:
            z = s.height / 2.0
            # Solids are static triangle-mesh prisms: Bullet's ray and distance queries
            # against triangles are exact, while its convex box and cylinder queries
            # (GJK with rounded margins) are off by up to 0.7 mm (boxes, near corners)
            # and 1.8 mm (cylinders).
            verts, tris = _prism(s)
            key = (s.shape, tuple(s.size), s.radius, s.height)
            if key not in self._shapes:
                self._shapes[key] = c.createCollisionShape(p.GEOM_MESH, vertices=verts, indices=tris)
            cols.append(self._shapes[key])
            if self.gui and visible:
                viss.append(c.createVisualShape(p.GEOM_MESH, vertices=verts, indices=tris,
                                                rgbaColor=[0.95, 0.95, 0.95, 1] if s.kind == "wall" else [0.9, 0.9, 0.8, 1]))
            else:
                viss.append(-1)
            poss.append([s.center[0] * MM, s.center[1] * MM, z * MM])
            orns.append(list(p.getQuaternionFromEuler([0, 0, s.angle])))
        base_pos = poss[0]
        n = len(solids) - 1
        # link frames relative to the base frame (which is rotated by the base orientation)
        inv_pos, inv_orn = p.invertTransform(base_pos, orns[0])
        lpos, lorn = [], []
        for q, o in zip(poss[1:], orns[1:]):
            a, b = p.multiplyTransforms(inv_pos, inv_orn, q, o)
            lpos.append(list(a))
            lorn.append(list(b))
        body = c.createMultiBody(
            baseMass=0, baseCollisionShapeIndex=cols[0], baseVisualShapeIndex=viss[0],
            basePosition=base_pos, baseOrientation=orns[0],
            linkMasses=[0] * n, linkCollisionShapeIndices=cols[1:], linkVisualShapeIndices=viss[1:],
            linkPositions=lpos, linkOrientations=lorn,
            linkInertialFramePositions=[[0, 0, 0]] * n, linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
            linkParentIndices=[0] * n, linkJointTypes=[p.JOINT_FIXED] * n, linkJointAxis=[[0, 0, 1]] * n)
        for link in range(-1, n):
            c.setCollisionFilterGroupMask(body, link, group, mask)
        return body

    # --- queries (mm in, mm out) ---
    def clearance(self, x_mm: float, y_mm: float, horizon_mm: float = CLEARANCE_HORIZON_MM) -> float:
        """Distance from the point (at collision height) to the nearest solid, or `horizon_mm`
        if none is nearer (a lower bound then). Negative: the point is inside a solid."""
        if self.body < 0:
            return horizon_mm
        pts = self._closest_points(bodyA=-1, bodyB=self.body, distance=horizon_mm * MM,
                                           collisionShapeA=self._probe,
                                           collisionShapePositionA=(x_mm * MM, y_mm * MM, COLLISION_Z_MM * MM))
        if not pts:
            return horizon_mm
        return min(q[8] for q in pts) / MM + PROBE_RADIUS_MM

    def cast(self, origins_mm: np.ndarray, ends_mm: np.ndarray, z_mm: float):
        """Cast rays (n, 2) -> (n, 2) at height z; returns hit fraction (1 = no hit),
        solid index (-1 none), hit normal (n, 2)."""
        n = len(origins_mm)
        if self.body < 0 or n == 0:
            return np.ones(n), -np.ones(n, dtype=int), np.zeros((n, 2))
        fr = np.empty((n, 3))
        fr[:, :2] = origins_mm
        fr[:, 2] = z_mm
        fr *= MM
        to = np.empty((n, 3))
        to[:, :2] = ends_mm
        to[:, 2] = z_mm
        to *= MM
        res = self.ray_test_batch(fr, to)
        body = self.body
        frac = np.array([r[2] if r[0] == body else 1.0 for r in res])
        idx = np.array([r[1] + 1 if r[0] == body else -1 for r in res])
        nrm = np.array([r[4][:2] if r[0] == body else (0.0, 0.0) for r in res])
        return frac, idx, nrm
