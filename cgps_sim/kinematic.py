"""Kinematic mode: the Khepera as exact differential-drive arcs per 10 ms tick, pybullet deciding overlaps (docs/design.md "The robot")."""
from __future__ import annotations

import math

from . import khepera as K
from .arena import point_clearance_2d
from .measures import Measures
from .world import CLEARANCE_HORIZON_MM, StaticWorld

# A contact ends when the body is this far from every solid again; touching a
# wall while wiggling against it is one contact, not one per tick.
CONTACT_RELEASE_MM = 1.0
# The robot's disc is tested against the world at most this far apart along its
# path (mm); a tick that moves further is split.
MAX_CHECK_TRAVEL_MM = 4.0
# Safety margin on cached clearances (mm).
_EPS_MM = 1e-6


class KinematicRobot:
    """The robot's pose, encoders and contact in a `StaticWorld` (the same shape as
    `physics.PhysicsRobot`: `place`, `run`, `get_state`/`set_state`).

    The robot is no pybullet body: each tick's new pose is tested for overlap with
    the arena's static body, and reverted on overlap (the wheels stall).
    `clearance_cache` skips the tests that cannot fail (see `run`); the outcome is
    identical, off: a pybullet test every tick.
    """

    def __init__(self, world: StaticWorld, spec: K.RobotSpec, clearance_cache: bool = True):
        self.world = world
        self.spec = spec
        self.clearance_cache = bool(clearance_cache)
        self.exact_checks = 0  # pybullet overlap tests done (for the benchmark)
        self.x = self.y = self.th = 0.0
        self.in_contact = False
        self.reset_counters()
        self.forget()

    def reset_counters(self):
        self.enc_l = self.enc_r = 0
        self.speed_l = self.speed_r = 0

    def forget(self):
        """The solids changed (or the robot was moved): no cached clearance, no refused move."""
        self._clear, self._travel = -math.inf, 0.0
        self._blocked_key = None

    def place(self, x: float, y: float, th: float):
        self.x, self.y, self.th = x, y, th
        self._clear, self._travel = -math.inf, 0.0
        self.in_contact = False

    def edge_clearance(self, x: float, y: float) -> float:
        """Distance from the body's edge at (x, y) to the floor's edge (negative: beyond it)."""
        W, H = self.world.arena.size
        return min(x, W - x, y, H - y) - self.spec.body_radius_mm

    def note_clearance(self, d_mm: float):
        """The exact 2D distance from the body's edge to the solids at the current pose
        (measured by the env at the end of a step): a bound for skipping overlap tests,
        shrunk by more than the meshes' polygon error so that it never skips a test
        pybullet would fail. Kept if pybullet's own clearance at this pose is known."""
        R = self.spec.body_radius_mm
        if not (self._travel == 0.0 and -math.inf < self._clear < CLEARANCE_HORIZON_MM - R - 1.0):
            if self.clearance_cache:
                d_mm = min(d_mm, self.edge_clearance(self.x, self.y))
                self._clear, self._travel = d_mm - self.world.mesh_tolerance_mm, 0.0

    def get_state(self) -> dict:
        # the clearance cache decides only which ticks are tested; kept so that a
        # resumed run takes the very same (floating-point) path
        return {"clearance_cache": [None if self._clear == -math.inf else self._clear, self._travel]}

    def set_state(self, st: dict):
        clear, travel = st.get("clearance_cache", [None, 0.0])
        self._clear, self._travel = (-math.inf if clear is None else float(clear)), float(travel)
        self._blocked_key = None

    def run(self, cl: int, cr: int, slip_l: float, slip_r: float, n_ticks: int, measures: Measures):
        """n_ticks ticks of exact arcs at wheel speeds (cl, cr) units, each wheel's travel
        scaled by (1 + slip); every tick counted in `measures`.

        Every tick's new pose is tested for overlap with the arena's static body, with the
        exact 2D solids and with the floor's edge; on overlap the centre stays where it
        was, the wheels stall but for the part of their motion that turns the body on
        the spot (which is kept: a round body never turns into a solid), and the robot is in contact until it is CONTACT_RELEASE_MM clear
        again. The robot is never inside a solid by either geometry (pybullet's cylinders
        are polygons whose edges cut up to `mesh_tolerance_mm` into the true circle) and
        never beyond the floor. pybullet decides every test the exact distance leaves open;
        a test that cannot is skipped: while the distance moved since a known clearance
        is below it (a conservative-advancement bound), or when the exact 2D distance
        to the solids exceeds the meshes' tolerance. A move refused from the same pose
        is refused again without asking. Ticks that cannot touch anything nor enter
        a dark area are one closed-form arc. Off (`clearance_cache=False`), pybullet
        tests every tick; outcomes are the same (tests/test_sim_world.py)."""
        spec = self.spec
        R = spec.body_radius_mm
        world = self.world
        arena = world.arena
        dl = cl * spec.mm_per_pulse * (1.0 + slip_l)
        dr = cr * spec.mm_per_pulse * (1.0 + slip_r)
        travel = abs(0.5 * (dl + dr))  # bounds how far the centre moves in a tick
        n_sub = max(1, math.ceil(travel / MAX_CHECK_TRAVEL_MM))
        lx, ly, dth = K.arc_chord(dl / n_sub, dr / n_sub, spec.wheel_base_mm)
        sub_travel = travel / n_sub
        x, y, th = self.x, self.y, self.th
        clear, acc = self._clear, self._travel
        in_contact = self.in_contact
        meas = measures
        has_dark = bool(arena.dark_areas)
        enc_l, enc_r = self.enc_l, self.enc_r
        sl = sr = 0
        cache = self.clearance_cache
        tol = world.mesh_tolerance_mm
        W, H = arena.size  # the floor's edge stops the robot like a wall (the sensors see nothing there)
        clearance_2d = point_clearance_2d
        checks = 0
        cos, sin = math.cos, math.sin
        n = n_ticks
        total = travel * n
        # the centre stays within `total` of where it is: no dark area that far, no dark ticks
        has_dark = has_dark and arena.dark_area_near(x, y, total)
        blocked_key = self._blocked_key
        remaining = n
        while remaining > 0:
            if cache and n_sub == 1 and not in_contact and not has_dark and clear > -math.inf:
                # free running: ticks that cannot touch a solid (nor enter a dark area) are
                # identical arcs, composed in closed form
                k = remaining if travel == 0.0 else min(remaining, math.ceil((clear - _EPS_MM - acc) / travel) - 1)
                if k >= 2 or (k >= 1 and travel == 0.0):
                    fx, fy, fth = K.arc_chord(dl * k, dr * k, spec.wheel_base_mm)
                    c, s = cos(th), sin(th)
                    if meas.band_settled(k * travel):
                        meas.free_run(k, travel)
                    else:  # the measures see each tick's pose (the path is still one arc)
                        for j in range(1, k + 1):
                            jx, jy, _ = K.arc_chord(dl * j, dr * j, spec.wheel_base_mm)
                            meas.tick(x + c * jx - s * jy, y + s * jx + c * jy, travel, False, False)
                    x, y, th = x + c * fx - s * fy, y + s * fx + c * fy, th + fth
                    acc += k * travel
                    enc_l += k * cl
                    enc_r += k * cr
                    sl, sr = cl, cr
                    remaining -= k
                    continue
            remaining -= 1
            nx, ny, nth = x, y, th
            blocked = False
            if cache and blocked_key is not None and blocked_key == (x, y, th, lx, ly, dth, n_sub):
                # the same move from the same pose was just refused: it is refused again
                blocked, n_sub_run = True, 0
            else:
                n_sub_run = n_sub
            d_end = None  # the exact distance to the solids at the tick's end, if computed
            for _s in range(n_sub_run):
                c, s = cos(nth), sin(nth)
                nx, ny, nth = nx + c * lx - s * ly, ny + s * lx + c * ly, nth + dth
                d_end = None
                if sub_travel > 0.0:
                    if cache and acc + sub_travel < clear - _EPS_MM:
                        acc += sub_travel
                        continue
                    # the exact 2D distance to the solids and the floor's edge
                    q2 = d_end = clearance_2d(arena, (nx, ny)) - R
                    e = min(nx, W - nx, ny, H - ny) - R
                    if e < q2:
                        q2 = e
                    if cache and q2 > tol:  # settles every case but a near touch
                        clear, acc = q2 - tol, 0.0
                        continue
                    if q2 >= 0.0:
                        checks += 1  # pybullet decides
                        q = world.clearance(nx, ny) - R
                    if q2 < 0.0 or q < 0.0:
                        blocked = True
                        blocked_key = (x, y, th, lx, ly, dth, n_sub)
                        break
                    clear, acc = (q if q < q2 else q2), 0.0
            if blocked:
                # the centre stays where it was; the wheels stall against the obstacle, all
                # but the part of their motion that turns the round body on the spot (a
                # Khepera pressed against a wall with one wheel faster turns, its wheels
                # slipping: turning about its centre never brings it into anything)
                spin = int((cr - cl) / 2)
                if spin:
                    th += (dr - dl) / spec.wheel_base_mm
                    enc_l -= spin
                    enc_r += spin
                sl, sr = -spin, spin
                clear, acc = -math.inf, 0.0
                in_contact = True
                moved = 0.0
                d_end = None
            else:
                moved = travel
                x, y, th = nx, ny, nth
                enc_l += cl
                enc_r += cr
                sl, sr = cl, cr
                if in_contact:  # released once CONTACT_RELEASE_MM clear, exactly and as pybullet measures it
                    q2 = d_end = clearance_2d(arena, (x, y)) - R
                    e = min(x, W - x, y, H - y) - R
                    if e < q2:
                        q2 = e
                    if cache and q2 - tol >= CONTACT_RELEASE_MM:
                        in_contact = False
                        clear, acc = q2 - tol, 0.0
                    elif cache and q2 < CONTACT_RELEASE_MM:
                        clear, acc = q2 - tol, 0.0  # a lower bound (maybe negative)
                    else:
                        checks += 1
                        q = world.clearance(x, y) - R
                        clear, acc = (q if q < q2 else q2), 0.0
                        in_contact = clear < CONTACT_RELEASE_MM
            meas.tick(x, y, moved, in_contact, has_dark and arena.in_dark(x, y), d_end)
        self.x, self.y, self.th = x, y, th
        self._clear, self._travel = clear, acc
        self._blocked_key = blocked_key
        self.in_contact = in_contact
        self.enc_l, self.enc_r = enc_l, enc_r
        self.speed_l, self.speed_r = sl, sr
        self.exact_checks += checks
