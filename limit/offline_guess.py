"""The initial guess of the offline minimum-time trajectory (:mod:`limit.offline`).

The clear path's limit lap (:mod:`limit.lap`) gives the speed along the path and, from it,
the time at every grid point. Each obstacle is met where that timed car comes closest to it
(a moving one at its predicted position then); the guess swerves to the middle of the gap on
the obstacle's passing side: by default the side with the larger gap between the circle and
the road's edge (:func:`larger_gap_sides`). The lateral offset holds over the obstacle's
length plus the car's and blends in and out over :data:`RAMP_LENGTH` by a raised cosine;
where two obstacles' ramps overlap, the nearer obstacle's offset wins. The other passing
side of one obstacle starts from a solution swerved there (:func:`swerved`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.obstacles import CircleObstacle
from nearlimit.path import ReferencePath

RAMP_LENGTH = 15.0  # m, path length over which the guess swerves out to an obstacle's side


@dataclass(frozen=True)
class Encounter:
    """Where the guessed car meets an obstacle: its centre's place along the path then."""

    s: float  # m, arc length of the closest path point to the centre
    offset: float  # m, the centre's lateral offset there (positive left)
    time: float  # s, when the guessed car is there


@dataclass(frozen=True)
class Guess:
    """States at the grid points ``s`` (N+1,) m: ``lateral`` m, ``relative_heading`` rad (to
    the path's tangent), ``speed`` m/s, ``time`` s."""

    s: np.ndarray
    lateral: np.ndarray
    relative_heading: np.ndarray
    speed: np.ndarray
    time: np.ndarray


def timed_along_path(s: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """(N+1,) s: the time at each grid point s (N+1,) m of a car at ``speed`` (N+1,) m/s,
    ds over the mean speed of each interval (as :func:`nearlimit.qss` times its laps)."""
    mean = np.maximum((speed[1:] + speed[:-1]) / 2, 1e-3)
    return np.concatenate([[0.0], np.cumsum(np.diff(s) / mean)])


def encounters(
    path: ReferencePath, s: np.ndarray, time: np.ndarray, obstacles: tuple[CircleObstacle, ...]
) -> list[Encounter]:
    """Where a car at the path's points s (N+1,) m at times ``time`` (N+1,) s comes closest
    to each obstacle (at that obstacle's predicted position at the same time)."""
    points = path.position(s)
    found = []
    for obstacle in obstacles:
        centres = obstacle.centre_at(time)
        k = int(np.argmin(np.hypot(*(centres - points).T)))
        along, offset = path.project(centres[k], s_hint=s[k])
        found.append(Encounter(float(along), float(offset), float(time[k])))
    return found


def larger_gap_sides(
    meetings: list[Encounter], obstacles: tuple[CircleObstacle, ...], half_width: float
) -> tuple[int, ...]:
    """+1 (left) or -1 (right) per obstacle: the side with more road between the circle and
    the edge (left on a tie)."""
    return tuple(
        1 if half_width - (m.offset + o.radius) >= (m.offset - o.radius) + half_width else -1
        for m, o in zip(meetings, obstacles, strict=True)
    )


def gap_centre(
    meeting: Encounter, obstacle: CircleObstacle, side: int, half_width: float, car: CarGeometry
) -> float:
    """m: the lateral offset of the middle of the gap on ``side`` of the obstacle, kept so
    that the car's body stays on the road."""
    edge = side * half_width
    circle = meeting.offset + side * obstacle.radius
    room = half_width - car.half_width
    return float(np.clip((edge + circle) / 2, -room, room))


def _swerve_weight(
    s: np.ndarray, meeting: Encounter, obstacle: CircleObstacle, car: CarGeometry
) -> np.ndarray:
    """(N+1,) in [0, 1]: 1 over the obstacle's length plus the car's, a raised cosine over
    :data:`RAMP_LENGTH` either side, 0 beyond."""
    hold = obstacle.radius + car.half_length
    distance = np.maximum(np.abs(s - meeting.s) - hold, 0.0)
    return np.where(distance < RAMP_LENGTH, 0.5 * (1 + np.cos(np.pi * distance / RAMP_LENGTH)), 0.0)


def _relative_heading(path: ReferencePath, s: np.ndarray, lateral: np.ndarray) -> np.ndarray:
    """(N+1,) rad: the course to the path's tangent of a car at ``lateral`` (N+1,) m."""
    slope = np.gradient(lateral, s) / np.maximum(1 - lateral * path.curvature_at(s), 0.1)
    return np.arctan(slope)


def swerved(
    guess: Guess,
    path: ReferencePath,
    obstacle: CircleObstacle,
    meeting: Encounter,
    side: int,
    half_width: float,
    car: CarGeometry,
) -> Guess:
    """``guess`` (a solved trajectory) blended to the middle of the gap on ``side`` of one
    obstacle around where it meets it, the rest and the speeds kept: a start for the other
    passing side near a solution."""
    weight = _swerve_weight(guess.s, meeting, obstacle, car)
    target = gap_centre(meeting, obstacle, side, half_width, car)
    lateral = (1 - weight) * guess.lateral + weight * target
    heading = _relative_heading(path, guess.s, lateral)
    return Guess(guess.s, lateral, heading, guess.speed, guess.time)


def passing_guess(
    path: ReferencePath,
    s: np.ndarray,
    clear_speed: np.ndarray,
    obstacles: tuple[CircleObstacle, ...],
    meetings: list[Encounter],
    sides: tuple[int, ...],
    half_width: float,
    car: CarGeometry,
) -> Guess:
    """The guess of the module docstring on the grid s (N+1,) m, from the clear path's
    speeds ``clear_speed`` (N+1,) m/s, passing each obstacle on its side in ``sides``."""
    lateral = np.zeros_like(s)
    weight_held = np.zeros_like(s)
    for meeting, obstacle, side in zip(meetings, obstacles, sides, strict=True):
        weight = _swerve_weight(s, meeting, obstacle, car)
        wins = weight > weight_held
        lateral[wins] = weight[wins] * gap_centre(meeting, obstacle, side, half_width, car)
        weight_held = np.maximum(weight_held, weight)
    heading = _relative_heading(path, s, lateral)
    return Guess(s, lateral, heading, clear_speed, timed_along_path(s, clear_speed))
