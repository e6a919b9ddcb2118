"""The offline obstacle-aware minimum-time trajectory over a whole scenario.

The model is the point mass of the limit lap (:mod:`limit.lap`) freed from the path: the
car's centre of gravity moves with the path-frame accelerations of its own motion (a_t =
dV/dt, a_n = V^2 times the curvature of its own track), held inside the car's g-g-v diagram
at its speed (:mod:`limit.ggv`, quasi-steady as there), its body turned to its course angle.
It is written in the path's coordinates over arc length s (spatial, path-parametric: the
road's edges and static obstacles sit at fixed s, and the time is a state):

    dn/ds   = (1 - n kappa) tan(chi)                      n: lateral offset, m (left +)
    dchi/ds = sigma a_n / V^2 - kappa                     chi: course to the path's tangent, rad
    dV^2/ds = 2 sigma a_t                                 sigma = (1 - n kappa) / cos(chi)
    dt/ds   = sigma / V

on a grid of :data:`SPACING` m (the speed squared and the time integrated over each interval
with its mean values, as the QSS passes and their lap time do; the other two at the
interval's midpoint). The acceleration is (a_t, a_n) = lambda r(V, theta) (cos theta,
sin theta), 0 <= lambda <= 1, with r the diagram's boundary radius along theta (linear in
speed and in direction): inside the star-shaped diagram by bounds alone. Hard constraints on
every chord between two grid points (as :func:`nearlimit.plan_check.check_plan` samples a
plan: positions linear in time, the footprint turned to the chord): the footprint's corners
within the road's half width at both ends, and near each obstacle the footprint separated
from the circle at its predicted positions at both ends' times (:mod:`limit.footprint`),
:data:`CLEARANCE_MARGIN` m beyond what the check asks. It starts on the path, along it, at
the scenario's start speed, and is timed to the path's end (as the limit lap). Minimum time,
plus :data:`SMOOTHING` on the change of acceleration between intervals (bang-bang chatter).

CasADi + IPOPT, from the guess of :mod:`limit.offline_guess` (the clear path's limit lap,
swerving to the larger gap at each obstacle), then, for each obstacle the best trajectory so
far touches (within :data:`TOUCHING` of the margin) and whose other side has room for the
car, once more from that trajectory swerved to the other side; the fastest trajectory that
passes the plan check wins. IPOPT finds local minima: the result is the best of those starts.

The bound it gives (docs/design.md "The car's limit"): no car that keeps within the g-g-v
diagram at every instant (quasi-steady), whose body points along its motion, that starts as
the scenario does and keeps its footprint on the road and off the obstacles, reaches the
path's end sooner - up to IPOPT's local optimality over the starts tried and the grid.

Results are cached beside the limit laps (:func:`nearlimit.data_files.cache_directory`), per content:
the path, mu, start speed, half width, car, the obstacles' predicted motion and the diagram.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from dataclasses import asdict, dataclass, replace

import casadi as ca
import numpy as np

from limit.footprint import circle_separation, road_corner_offsets
from limit.ggv import GGVDiagram
from limit.lap import LimitLap, lap_key, limit_lap
from limit.offline_guess import (
    Encounter,
    Guess,
    encounters,
    larger_gap_sides,
    passing_guess,
    swerved,
)
from nearlimit.car import CarGeometry
from nearlimit.data_files import cache_directory, write_atomically
from nearlimit.obstacles import CircleObstacle, footprint_clearance
from nearlimit.path import ReferencePath
from nearlimit.plan_check import PlanCheck, check_plan
from nearlimit.planning import Plan

logger = logging.getLogger(__name__)

SPACING = 1.0  # m, the grid's spacing along the path
CLEARANCE_MARGIN = 0.02  # m, kept beyond the footprint's edge (chords against curved edges)
SMOOTHING = 1e-5  # s per (m/s^2)^2, weight on the change of acceleration between intervals
MAX_COURSE = 1.2  # rad, bound on the course's angle to the path's tangent
WINDOW_SLACK = 3.0  # m, beyond the reach of the footprint an obstacle is constrained within
MOVING_SLACK = 15.0  # m, more for a moving obstacle: its window follows the guessed times
WINDOW_ROUNDS = 3  # solves per start at most while a moving obstacle's window grows
_CACHE_VERSION = 1  # bump when the computation changes
_IPOPT = {
    "ipopt.print_level": 0,
    "print_time": False,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-6,
}
FIRST_ITERATIONS = 1500  # IPOPT's iteration cap from the guess
FLIP_ITERATIONS = 300  # from a solution swerved to one obstacle's other side (about 200 suffice)
FLIP_CPU_TIME = 60.0  # s, IPOPT's CPU-time cap on a flip: some stall in MUMPS' factorization
TOUCHING = 0.1  # m, an obstacle the best trajectory passes closer than this (beyond the
# margin) is one whose other side is tried


class OfflineError(ValueError):
    """Inputs the offline trajectory cannot be computed for."""


@dataclass(frozen=True)
class OfflineProblem:
    """What the obstacle-aware minimum time is computed for: a scenario's road and obstacles,
    the car's footprint and its g-g-v diagram (:func:`limit.lap.ggv_for` ``mu`` is the
    plant's)."""

    path: ReferencePath  # the reference path, arc length s in m
    mu: float  # road friction coefficient, dimensionless
    start_speed: float  # m/s, along the path at s = 0
    half_width: float  # m, the road's half width either side of the path
    obstacles: tuple[CircleObstacle, ...]  # circles with their predicted motion
    car: CarGeometry  # the footprint, m
    ggv: GGVDiagram  # the car's g-g-v diagram: boundary radii, m/s^2, over speed, m/s


@dataclass(frozen=True)
class OfflineTrajectory:
    """The minimum-time trajectory on the grid s (N+1,) m: ``time`` s, ``xy`` (N+1, 2) m,
    ``lateral`` m, ``relative_heading`` rad (course to the path's tangent), ``speed`` m/s;
    ``tangential``, ``normal`` (N,) m/s^2 on each interval."""

    s: np.ndarray
    time: np.ndarray
    xy: np.ndarray
    lateral: np.ndarray
    relative_heading: np.ndarray
    speed: np.ndarray
    tangential: np.ndarray
    normal: np.ndarray
    sides: tuple[int, ...]  # the passing side of each obstacle, +1 left / -1 right
    status: str  # IPOPT's word

    @property
    def lap_time(self) -> float:
        """s, at the path's end."""
        return float(self.time[-1])

    def as_plan(self) -> Plan:
        """The trajectory as a :class:`~nearlimit.planning.Plan` from t = 0 (for the plan
        check): states [n, chi, V, t], controls [a_t, a_n]."""
        step = np.diff(self.xy, axis=0)
        course = np.arctan2(step[:, 1], step[:, 0])
        return Plan(
            t=self.time,
            xy=self.xy,
            heading=np.append(course, course[-1]),
            speed=self.speed,
            accel=self.tangential,
            sigma=self.s,
            states=np.column_stack([self.lateral, self.relative_heading, self.speed, self.time]),
            controls=np.column_stack([self.tangential, self.normal]),
            model="point-mass",
            success=True,
            status=self.status,
        )


@dataclass(frozen=True)
class OfflineLap:
    """The obstacle-aware minimum time of a scenario beside its clear path's limit lap."""

    clear: LimitLap  # the clear path's limit lap (limit.lap)
    trajectory: OfflineTrajectory | None  # None when no start gave a clear trajectory
    starts: int  # starts solved (passing-side combinations)
    solve_time_s: float  # wall time of all the starts, s (0 when read from the cache)
    message: str  # why there is no trajectory, else empty
    min_clearance_m: float  # the plan check's footprint-to-circle distance (inf: none)
    max_footprint_offset_m: float  # the plan check's farthest corner from the path

    @property
    def lap_time(self) -> float | None:
        """s, None without a trajectory."""
        return None if self.trajectory is None else self.trajectory.lap_time


def _row(values) -> ca.DM:
    """A numpy vector (k,) as a CasADi row (1, k)."""
    return ca.DM(np.asarray(values, dtype=float)[None, :])


def _path_data(path: ReferencePath, s: np.ndarray) -> dict[str, np.ndarray]:
    heading = path.heading_at(s)
    return {
        "point": path.position(s),
        "tangent": np.column_stack([np.cos(heading), np.sin(heading)]),
        "curvature_mid": path.curvature_at((s[1:] + s[:-1]) / 2),
    }


def _radius_function(ggv: GGVDiagram) -> ca.Function:
    """r(V, theta) m/s^2: the boundary radius, linear in speed (held outside the grid) and in
    direction (periodic, tiled over [-3 pi, 3 pi))."""
    speeds = np.asarray(ggv.speeds, dtype=float)
    radii = np.asarray(ggv.radii, dtype=float)
    if len(speeds) == 1:
        speeds, radii = np.array([speeds[0], speeds[0] + 1.0]), np.vstack([radii, radii])
    directions = np.asarray(ggv.directions, dtype=float)
    angles = np.concatenate([directions - 2 * np.pi, directions, directions + 2 * np.pi])
    tiled = np.hstack([radii, radii, radii])
    table = ca.interpolant("ggv_radius", "bspline", [speeds, angles], tiled.ravel(order="F"))
    v, theta = ca.MX.sym("v"), ca.MX.sym("theta")
    held = ca.fmin(ca.fmax(v, speeds[0]), speeds[-1])
    return ca.Function("radius", [v, theta], [table(ca.vertcat(held, theta))])


def _obstacle_centres(obstacle: CircleObstacle, times: ca.MX, horizon: float):
    """The obstacle's centre (x, y) at the symbolic ``times`` (row), m: constants for a
    static one, a linear interpolant of its predicted motion over [0, horizon] s else."""
    if not obstacle.moving:
        return float(obstacle.x), float(obstacle.y)
    grid = np.linspace(0.0, horizon, int(horizon / 0.05) + 1)
    centres = obstacle.centre_at(grid)
    x = ca.interpolant("centre_x", "linear", [grid], centres[:, 0])
    y = ca.interpolant("centre_y", "linear", [grid], centres[:, 1])
    count = times.shape[1]
    return x.map(count)(times), y.map(count)(times)


def obstacle_window(
    points: np.ndarray,
    times: np.ndarray,
    obstacle: CircleObstacle,
    half_width: float,
    car: CarGeometry,
    slack: float,
) -> np.ndarray:
    """Indices (sorted) of the chords (between grid points k and k+1) on which the obstacle
    can come within reach of the footprint: either end's path point ``points`` (N+1, 2) m
    within the road's half width, the footprint's diagonal, the radius and ``slack`` of the
    obstacle's centre at that end's time ``times`` (N+1,) s."""
    reach = half_width + np.hypot(car.half_length, car.half_width) + obstacle.radius + slack
    near = np.hypot(*(obstacle.centre_at(times) - points).T) <= reach
    return np.flatnonzero(near[1:] | near[:-1])


class OfflineNLP:
    """The NLP of the module docstring for one problem and set of obstacle windows (chord
    indices, one array per obstacle), the obstacles' predicted motion interpolated over
    [0, ``horizon``] s; built once and solved from any guess."""

    def __init__(self, problem: OfflineProblem, windows: tuple[np.ndarray, ...], horizon: float):
        path, half_width, car, ggv = problem.path, problem.half_width, problem.car, problem.ggv
        count = max(int(np.ceil(path.length / SPACING)), 2)
        self.s = np.linspace(0.0, path.length, count + 1)
        self.windows = windows
        self.count = count
        data = _path_data(path, self.s)
        self._data = data
        ds = float(self.s[1] - self.s[0])
        nodes = count + 1
        n, chi, v, t = (ca.MX.sym(name, 1, nodes) for name in ("n", "chi", "v", "t"))
        share, theta = ca.MX.sym("lambda", 1, count), ca.MX.sym("theta", 1, count)
        phis = [ca.MX.sym(f"phi{i}", 1, len(w)) for i, w in enumerate(windows)]

        kappa = _row(data["curvature_mid"])
        n_mid, chi_mid = (n[0, :-1] + n[0, 1:]) / 2, (chi[0, :-1] + chi[0, 1:]) / 2
        v_mean = (v[0, :-1] + v[0, 1:]) / 2
        v2_mean = (v[0, :-1] ** 2 + v[0, 1:] ** 2) / 2
        stretch = (1 - n_mid * kappa) / ca.cos(chi_mid)
        radius = _radius_function(ggv).map(count)(v_mean, theta)
        tangential = share * radius * ca.cos(theta)
        normal = share * radius * ca.sin(theta)
        self._accelerations = ca.Function(
            "accelerations", [n, chi, v, t, share, theta], [tangential, normal]
        )
        dynamics = [
            ca.diff(n, 1, 1) - ds * (1 - n_mid * kappa) * ca.tan(chi_mid),
            ca.diff(chi, 1, 1) - ds * (stretch * normal / (v2_mean + 1e-3) - kappa),
            ca.diff(v**2, 1, 1) - 2 * ds * stretch * tangential,
            ca.diff(t, 1, 1) * v_mean - ds * stretch,
        ]
        g = [ca.vec(e) for e in dynamics]
        lbg = [np.zeros(4 * count)]
        ubg = [np.zeros(4 * count)]

        point, tangent = data["point"], data["tangent"]
        px = _row(point[:, 0]) - n * _row(tangent[:, 1])
        py = _row(point[:, 1]) + n * _row(tangent[:, 0])
        dx, dy = ca.diff(px, 1, 1), ca.diff(py, 1, 1)
        chord = ca.sqrt(dx**2 + dy**2 + 1e-12)
        ex, ey = dx / chord, dy / chord
        self._positions = ca.Function("positions", [n], [ca.vertcat(px, py)])
        edge = half_width - CLEARANCE_MARGIN
        for end in (slice(0, count), slice(1, nodes)):
            tx, ty = _row(tangent[end, 0]), _row(tangent[end, 1])
            left, right = road_corner_offsets(n[0, end], tx, ty, ex, ey, car)
            for offset in left:
                g.append(ca.vec(offset))
                lbg.append(np.full(count, -np.inf))
                ubg.append(np.full(count, edge))
            for offset in right:
                g.append(ca.vec(offset))
                lbg.append(np.full(count, -edge))
                ubg.append(np.full(count, np.inf))

        for obstacle, window, phi in zip(problem.obstacles, windows, phis, strict=True):
            if len(window) == 0:
                continue
            wx, wy = ca.cos(phi), ca.sin(phi)
            for shift in (0, 1):
                ends, chords = (window + shift).tolist(), window.tolist()
                cx, cy = _obstacle_centres(obstacle, t[0, ends], horizon)
                for margin in circle_separation(
                    wx, wy, px[0, ends], py[0, ends], ex[0, chords], ey[0, chords], cx, cy, car
                ):
                    g.append(ca.vec(margin))
                    lbg.append(np.full(len(window), obstacle.radius + CLEARANCE_MARGIN))
                    ubg.append(np.full(len(window), np.inf))

        jerk = ca.sumsqr(ca.diff(tangential, 1, 1)) + ca.sumsqr(ca.diff(normal, 1, 1))
        objective = t[0, -1] + SMOOTHING * jerk + 1e-3 * SMOOTHING * ca.sumsqr(ca.diff(theta, 1, 1))
        z = ca.vertcat(*(ca.vec(x) for x in (n, chi, v, t, share, theta, *phis)))
        nlp = {"x": z, "f": objective, "g": ca.vertcat(*g)}
        self._solvers = {
            cap: ca.nlpsol("offline", "ipopt", nlp, _IPOPT | {"ipopt.max_iter": cap} | extra)
            for cap, extra in (
                (FIRST_ITERATIONS, {}),
                (FLIP_ITERATIONS, {"ipopt.max_cpu_time": FLIP_CPU_TIME}),
            )
        }
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)
        self._sizes = [nodes] * 4 + [count] * 2 + [len(w) for w in windows]
        lower = [np.full(nodes, -half_width), np.full(nodes, -MAX_COURSE), np.zeros(nodes)]
        upper = [np.full(nodes, half_width), np.full(nodes, MAX_COURSE)]
        upper.append(np.full(nodes, ggv.top_speed))
        lower += [np.zeros(nodes), np.zeros(count), np.full(count, -3 * np.pi + 0.01)]
        upper += [np.full(nodes, np.inf), np.ones(count), np.full(count, 3 * np.pi - 0.01)]
        for w in windows:
            lower.append(np.full(len(w), -np.inf))
            upper.append(np.full(len(w), np.inf))
        for bounds, value in ((lower, 0.0), (upper, 0.0)):
            bounds[0][0] = value  # n(0) = 0
            bounds[1][0] = value  # chi(0) = 0
            bounds[3][0] = value  # t(0) = 0
        lower[2][0] = upper[2][0] = problem.start_speed
        self._lbx, self._ubx = np.concatenate(lower), np.concatenate(upper)
        self._radius = _radius_function(ggv)
        self._obstacles = problem.obstacles

    def initial_point(self, guess: Guess) -> np.ndarray:
        """The decision vector of ``guess``: the controls from its finite differences, the
        separating directions from the guessed car to each obstacle."""
        ds = float(self.s[1] - self.s[0])
        kappa = self._data["curvature_mid"]
        n, chi, v, t = guess.lateral, guess.relative_heading, guess.speed, guess.time
        stretch = (1 - (n[1:] + n[:-1]) / 2 * kappa) / np.cos((chi[1:] + chi[:-1]) / 2)
        tangential = (v[1:] ** 2 - v[:-1] ** 2) / (2 * ds * stretch)
        v2 = (v[1:] ** 2 + v[:-1] ** 2) / 2 + 1e-3
        normal = (np.diff(chi) / ds + kappa) * v2 / stretch
        theta = np.unwrap(np.arctan2(normal, tangential))
        radius = np.array(self._radius.map(self.count)((v[1:] + v[:-1]) / 2, theta)).ravel()
        share = np.clip(np.hypot(tangential, normal) / np.maximum(radius, 1e-6), 0.0, 1.0)
        xy = np.array(self._positions(n)).T
        mid = (xy[1:] + xy[:-1]) / 2
        phis = []
        for obstacle, window in zip(self._obstacles, self.windows, strict=True):
            away = obstacle.centre_at(t[window]) - mid[window]
            phis.append(np.arctan2(away[:, 1], away[:, 0]))
        parts = [n, chi, v, t, share, np.clip(theta, -3 * np.pi + 0.02, 3 * np.pi - 0.02), *phis]
        return np.concatenate(parts)

    def solve(
        self, guess: Guess, sides: tuple[int, ...], iterations: int = FIRST_ITERATIONS
    ) -> OfflineTrajectory | None:
        """IPOPT from ``guess`` within ``iterations`` (:data:`FIRST_ITERATIONS` or
        :data:`FLIP_ITERATIONS`): the trajectory, None when IPOPT fails."""
        solver = self._solvers[iterations]
        solution = solver(
            x0=self.initial_point(guess),
            lbx=self._lbx,
            ubx=self._ubx,
            lbg=self._lbg,
            ubg=self._ubg,
        )
        stats = solver.stats()
        status = stats["return_status"]
        logger.debug(
            "offline start %s: IPOPT %s after %d iterations, %.1f s",
            sides,
            status,
            stats["iter_count"],
            stats.get("t_wall_total", float("nan")),
        )
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            logger.info("offline start %s: IPOPT %s", sides, status)
            return None
        z = np.array(solution["x"]).ravel()
        n, chi, v, t, share, theta = np.split(z, np.cumsum(self._sizes))[:6]
        tangential, normal = self._accelerations(n, chi, v, t, share, theta)
        return OfflineTrajectory(
            self.s,
            t,
            np.array(self._positions(n)).T,
            n,
            chi,
            v,
            np.array(tangential).ravel(),
            np.array(normal).ravel(),
            sides,
            status,
        )


def passing_sides(
    trajectory: OfflineTrajectory, path: ReferencePath, obstacles: tuple[CircleObstacle, ...]
) -> tuple[int, ...]:
    """+1 (left) or -1 (right) per obstacle: the side of it the trajectory passes, where it
    comes closest to the obstacle's predicted centre."""
    sides = []
    for obstacle in obstacles:
        centres = obstacle.centre_at(trajectory.time)
        k = int(np.argmin(np.hypot(*(centres - trajectory.xy).T)))
        _, offset = path.project(centres[k], s_hint=trajectory.s[k])
        sides.append(1 if trajectory.lateral[k] > offset else -1)
    return tuple(sides)


def _clearance(trajectory: OfflineTrajectory, obstacle: CircleObstacle, car: CarGeometry) -> float:
    """m: the trajectory's footprint (at its grid points) to the obstacle, beyond the margin."""
    plan = trajectory.as_plan()
    gaps = footprint_clearance(
        plan.xy,
        plan.heading,
        car.half_length,
        car.half_width,
        obstacle.centre_at(plan.t),
        obstacle.radius,
    )
    return float(gaps.min()) - CLEARANCE_MARGIN


def _as_guess(trajectory: OfflineTrajectory) -> Guess:
    return Guess(
        trajectory.s,
        trajectory.lateral,
        trajectory.relative_heading,
        trajectory.speed,
        trajectory.time,
    )


def _blocking_obstacle(
    meetings: list[Encounter],
    obstacles: tuple[CircleObstacle, ...],
    half_width: float,
    car: CarGeometry,
) -> int | None:
    """1-based index of the first static obstacle that leaves the car's body no gap on either
    side (the road is closed: no trajectory reaches the end), else None."""
    need = 2 * (car.half_width + CLEARANCE_MARGIN)
    for index, (meeting, obstacle) in enumerate(zip(meetings, obstacles, strict=True), start=1):
        left = half_width - (meeting.offset + obstacle.radius)
        right = meeting.offset - obstacle.radius + half_width
        if not obstacle.moving and max(left, right) < need:
            return index
    return None


def _flippable(
    meetings: list[Encounter],
    obstacles: tuple[CircleObstacle, ...],
    sides: tuple[int, ...],
    half_width: float,
    car: CarGeometry,
) -> list[int]:
    """Indices (0-based) of the obstacles whose other side has room for the car's body."""
    need = 2 * (car.half_width + CLEARANCE_MARGIN)
    return [
        i
        for i, (m, o, side) in enumerate(zip(meetings, obstacles, sides, strict=True))
        if half_width + side * m.offset - o.radius >= need
    ]


def _windows(
    problem: OfflineProblem, s: np.ndarray, times: np.ndarray, moving_slack: float
) -> tuple[np.ndarray, ...]:
    points = problem.path.position(s)
    return tuple(
        obstacle_window(
            points,
            times,
            o,
            problem.half_width,
            problem.car,
            moving_slack if o.moving else WINDOW_SLACK,
        )
        for o in problem.obstacles
    )


@dataclass
class _Search:
    """The multi-start search's state: its problem and horizon (s, the obstacles' predicted
    motion is interpolated over [0, horizon]), the NLP (rebuilt when a window grows) and the
    best."""

    problem: OfflineProblem
    horizon: float
    nlp: OfflineNLP
    best: OfflineTrajectory | None = None
    best_check: PlanCheck | None = None
    starts: int = 0


def _solve_start(
    search: _Search, guess: Guess, sides: tuple[int, ...], iterations: int = FIRST_ITERATIONS
) -> None:
    """One start: solve, check, grow a moving obstacle's window and solve again while the
    check fails on one; keep the trajectory when it passes and beats the best."""
    problem = search.problem
    search.starts += 1
    for _ in range(WINDOW_ROUNDS):
        trajectory = search.nlp.solve(guess, sides, iterations)
        if trajectory is None:
            return
        check = check_plan(
            trajectory.as_plan(), problem.path, problem.half_width, problem.obstacles, problem.car
        )
        if check.safe:
            trajectory = replace(
                trajectory, sides=passing_sides(trajectory, problem.path, problem.obstacles)
            )
            if search.best is None or trajectory.lap_time < search.best.lap_time:
                search.best, search.best_check = trajectory, check
            return
        grown = _windows(problem, search.nlp.s, trajectory.time, WINDOW_SLACK)
        union = tuple(
            np.union1d(old, new) for old, new in zip(search.nlp.windows, grown, strict=True)
        )
        if all(len(u) == len(w) for u, w in zip(union, search.nlp.windows, strict=True)):
            logger.info("offline start %s fails the plan check: %s", sides, check.reason)
            return
        search.nlp = OfflineNLP(problem, union, search.horizon)
        guess = _as_guess(trajectory)


def compute_offline_lap(problem: OfflineProblem) -> OfflineLap:
    """The search of the module docstring (no cache; :func:`offline_lap` caches it)."""
    path, start_speed, half_width = problem.path, problem.start_speed, problem.half_width
    obstacles, car = problem.obstacles, problem.car
    begun = time.perf_counter()
    clear = limit_lap(path, problem.mu, start_speed, problem.ggv)
    horizon = 3.0 * clear.lap_time + 30.0
    count = max(int(np.ceil(path.length / SPACING)), 2)
    s = np.linspace(0.0, path.length, count + 1)
    speed = np.maximum(clear.profile.speed_at(s), 0.5)
    speed[0] = start_speed
    timed = passing_guess(path, s, speed, (), [], (), half_width, car).time
    meetings = encounters(path, s, timed, obstacles)
    blocking = _blocking_obstacle(meetings, obstacles, half_width, car)
    if blocking is not None:
        message = f"obstacle {blocking} leaves the car no gap: the road is closed"
        return OfflineLap(clear, None, 0, time.perf_counter() - begun, message, np.inf, np.inf)
    windows = _windows(problem, s, timed, MOVING_SLACK)
    search = _Search(problem, horizon, OfflineNLP(problem, windows, horizon))
    sides = larger_gap_sides(meetings, obstacles, half_width)
    tried = [sides]
    _solve_start(
        search,
        passing_guess(path, s, speed, obstacles, meetings, sides, half_width, car),
        sides,
    )
    for index in range(len(obstacles)):
        best = search.best
        base = best.sides if best is not None else sides
        if index not in _flippable(meetings, obstacles, base, half_width, car):
            continue
        if best is not None and _clearance(best, obstacles[index], car) > TOUCHING:
            continue  # the best does not touch it: the other side only adds a constraint
        flipped = tuple(-side if i == index else side for i, side in enumerate(base))
        if flipped in tried:
            continue
        tried.append(flipped)
        if best is None:
            guess = passing_guess(path, s, speed, obstacles, meetings, flipped, half_width, car)
            _solve_start(search, guess, flipped)
            continue
        guess = swerved(
            _as_guess(best),
            path,
            obstacles[index],
            meetings[index],
            flipped[index],
            half_width,
            car,
        )
        _solve_start(search, guess, flipped, FLIP_ITERATIONS)
    elapsed = time.perf_counter() - begun
    if search.best is None:
        message = f"no start of {search.starts} gave a trajectory that passes the plan check"
        return OfflineLap(clear, None, search.starts, elapsed, message, np.inf, np.inf)
    check = search.best_check
    return OfflineLap(
        clear,
        search.best,
        search.starts,
        elapsed,
        "",
        check.min_obstacle_clearance_m,
        check.max_footprint_offset_m,
    )


def offline_key(problem: OfflineProblem) -> str:
    """The cache key: the limit lap's (:func:`limit.lap.lap_key`) and a hash of the half
    width, the car and each obstacle's radius and predicted centres (every 0.5 s up to three
    times the clear lap and a half minute: the times the search can reach)."""
    path, start_speed = problem.path, problem.start_speed
    digest = hashlib.sha256(lap_key(path, problem.mu, start_speed, problem.ggv).encode())
    digest.update(
        json.dumps([problem.half_width, asdict(problem.car), _CACHE_VERSION, SPACING]).encode()
    )
    horizon = 3.0 * path.length / max(start_speed, 1.0) + 30.0
    times = np.arange(0.0, horizon, 0.5)
    for obstacle in problem.obstacles:
        digest.update(np.round(obstacle.centre_at(times), 9).tobytes())
        digest.update(json.dumps(obstacle.radius).encode())
    return digest.hexdigest()[:24]


_ARRAYS = ("s", "time", "xy", "lateral", "relative_heading", "speed", "tangential", "normal")


def _to_json(lap: OfflineLap) -> dict:
    data = {
        "starts": lap.starts,
        "solve_time_s": lap.solve_time_s,
        "message": lap.message,
        "min_clearance_m": lap.min_clearance_m if np.isfinite(lap.min_clearance_m) else None,
        "max_footprint_offset_m": lap.max_footprint_offset_m,
        "trajectory": None,
    }
    if lap.trajectory is not None:
        trajectory = {name: getattr(lap.trajectory, name).tolist() for name in _ARRAYS}
        trajectory |= {"sides": list(lap.trajectory.sides), "status": lap.trajectory.status}
        data["trajectory"] = trajectory
    return data


def _from_json(data: dict, clear: LimitLap) -> OfflineLap:
    trajectory = None
    if data["trajectory"] is not None:
        stored = data["trajectory"]
        trajectory = OfflineTrajectory(
            **{name: np.array(stored[name]) for name in _ARRAYS},
            sides=tuple(stored["sides"]),
            status=stored["status"],
        )
    clearance = data["min_clearance_m"]
    return OfflineLap(
        clear,
        trajectory,
        data["starts"],
        data["solve_time_s"],
        data["message"],
        np.inf if clearance is None else clearance,
        data["max_footprint_offset_m"],
    )


def offline_lap(problem: OfflineProblem, cache: bool = True) -> OfflineLap:
    """The obstacle-aware minimum time of the module docstring for ``problem``, from the
    cache when it holds it."""
    half_width, car = problem.half_width, problem.car
    if not half_width > car.half_width:
        raise OfflineError(
            f"half_width must exceed the car's half width {car.half_width} m, got {half_width}"
        )
    if len(problem.ggv.speeds) < 2:
        raise OfflineError("the offline trajectory needs a g-g-v diagram with two speeds or more")
    file = cache_directory() / "offline_laps" / f"{offline_key(problem)}.json"
    if cache and file.is_file():
        clear = limit_lap(problem.path, problem.mu, problem.start_speed, problem.ggv)
        return _from_json(json.loads(file.read_text()), clear)
    lap = compute_offline_lap(problem)
    if cache:
        file.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(file, json.dumps(_to_json(lap)))
    return lap
