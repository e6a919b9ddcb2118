"""Computing the g-g-v diagram from the plant (:mod:`limit.steady_state`).

At each speed, every direction of the (a_t, a_n) plane is solved for the largest
quasi-steady acceleration: driving in every direction, braking as well where a_t < 0. IPOPT
finds a local maximum, and the force curves make several (a braking turn limited by the
front axle or by the unloaded inner rear wheel): each direction starts from two cold points
(:func:`limit.steady_state.cold_guess`) and from its neighbours' solutions, in sweeps from
pure acceleration round to pure braking and back on each side, and keeps the largest
converged answer. A direction where nothing converges is an error naming its speed and
direction (the diagram would hold a hole).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from limit.ggv import GGVDiagram
from limit.steady_state import TORQUE, SteadyState, SteadyStateSolver, cold_guess
from sim.vehicle import VehicleParams

logger = logging.getLogger(__name__)

DEFAULT_SPEEDS = tuple(float(v) for v in np.arange(5.0, 45.0 + 1e-9, 2.5))  # m/s
DEFAULT_DIRECTIONS = 36  # directions over the full turn, every 10 degrees
_COLD_MAGNITUDES = (1.0, 4.0)  # m/s^2, the cold starts' accelerations


class GGVComputeError(RuntimeError):
    """A g-g-v direction where no start converged."""


@dataclass(frozen=True)
class _Best:
    point: SteadyState
    z: np.ndarray  # decision vector (limit.steady_state)
    braking: bool


def _starts(
    solver: SteadyStateSolver, speed: float, theta: float, braking: bool, known: list[_Best]
) -> list[np.ndarray]:
    """Starting decision vectors: the cold starts and the known solutions (another
    problem's with this problem's cold torque)."""
    cold = [cold_guess(speed, theta, braking, solver.vehicle, m) for m in _COLD_MAGNITUDES]
    starts = []
    for best in known:
        start = best.z.copy()
        if best.braking != braking:
            start[TORQUE] = cold[0][TORQUE]
        starts.append(start)
    return cold + starts


def _improve(
    solver: SteadyStateSolver, speed: float, theta: float, known: list[_Best]
) -> _Best | None:
    """The best converged solve along ``theta`` from :func:`_starts` over both problems
    (braking only where a_t can be < 0)."""
    problems = (False, True) if np.cos(theta) < 1e-9 else (False,)
    best = None
    for braking in problems:
        for start in _starts(solver, speed, theta, braking, known):
            point, z = solver.solve(speed, theta, braking, start)
            if point.converged and (best is None or point.magnitude > best.point.magnitude):
                best = _Best(point, z, braking)
    return best


def boundary_at_speed(
    solver: SteadyStateSolver, speed: float, angles: np.ndarray
) -> list[SteadyState]:
    """The boundary's points along ``angles`` (k,) rad, each as the module docstring finds it."""
    k = len(angles)
    start = int(np.argmin(np.abs(angles)))
    left = [(start + i) % k for i in range(k // 2 + 1)]
    right = [(start - i) % k for i in range(k - k // 2)]
    best: list[_Best | None] = [None] * k
    for side in (left, right):
        for sweep in (side, side[::-1]):
            previous = None
            for j in sweep:
                known = [b for b in (previous, best[j]) if b is not None]
                found = _improve(solver, speed, angles[j], known)
                if found is not None and (
                    best[j] is None or found.point.magnitude > best[j].point.magnitude
                ):
                    best[j] = found
                previous = best[j]
    missing = [j for j in range(k) if best[j] is None]
    if missing:
        raise GGVComputeError(
            f"no quasi-steady solve converged at {speed} m/s, directions "
            f"{[round(float(np.degrees(angles[j]))) for j in missing]} deg"
        )
    return [b.point for b in best]


def compute_ggv(
    speeds: tuple[float, ...] = DEFAULT_SPEEDS,
    directions: int = DEFAULT_DIRECTIONS,
    vehicle: VehicleParams | None = None,
    mu: float = 1.0,
    progress: Callable[[int], None] | None = None,
) -> GGVDiagram:
    """The g-g-v diagram of the plant at ``speeds`` (m/s) over ``directions`` equal angles
    in [-pi, pi) (module docstring). ``progress`` is called with 1 after each speed."""
    solver = SteadyStateSolver(vehicle, mu)
    angles = -np.pi + 2 * np.pi * np.arange(directions) / directions
    radii = []
    for speed in speeds:
        radii.append(tuple(p.magnitude for p in boundary_at_speed(solver, speed, angles)))
        if progress:
            progress(1)
    metadata = {
        "vehicle": "BMW 320i (CommonRoad vehicle 2), sim.vehicle.VehicleParams defaults",
        "model": "quasi-steady states of sim.plant.dynamics (limit.steady_state), IPOPT",
        "frame": "path frame: a_t = dV/dt, a_n = V^2 kappa, m/s^2",
    }
    return GGVDiagram(
        speeds=tuple(float(v) for v in speeds),
        directions=tuple(float(a) for a in angles),
        radii=tuple(radii),
        mu=float(mu),
        metadata=metadata,
    )
