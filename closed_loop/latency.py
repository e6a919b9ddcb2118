"""Planning latency, as a real car has it: the plant keeps driving while the planner solves.

With no latency (the paper's setup, the default) the simulation pauses while the planner
solves and the new plan takes over at once. With a latency L (s) the request made at a
replanning time t_r is for the time t_r + L, rounded up to the controller period
(:func:`takeover_delay`), and starts from the state predicted there: the tracked plan's state
at that time when the request is stitched, else the measured state carried forward at
constant body velocity and yaw rate (:func:`predicted_state`). The car tracks the previous
plan until the new one takes over at t_r + L.

``measured``: L is each solve's own wall time. The request cannot know it before the solve,
so it predicts to the last solve's latency (none before the first); the plan takes over once
its solve has ended and its start has come, whichever is later. Runs are then as
nondeterministic as the machine's timing.

One planner solves one request at a time: a replanning tick that comes while a solve is still
under way (L above the replanning period) is skipped. The first plan is solved before the run
starts: there is no plan to drive on before it.
"""

from __future__ import annotations

import math

import numpy as np

from nearlimit.planning import DI

MEASURED = "measured"  # RunConfig.latency: each solve's own wall time


def takeover_delay(seconds: float, control_period: float) -> float:
    """``seconds`` rounded up to a whole number of controller periods (s): the controller
    switches plans only at its own steps. A hair above a whole number (1e-9 periods) rounds
    down, so a latency given as a multiple of the period is that multiple."""
    periods = math.ceil(seconds / control_period - 1e-9)
    return max(periods, 0) * control_period


def predicted_state(state: np.ndarray, seconds: float) -> np.ndarray:
    """The double-integrator state (6,) [X, Y, psi, v_x, v_y, v_psi] ``seconds`` ahead of
    ``state`` at constant body-frame velocity and yaw rate: the heading turns by
    dpsi = v_psi t and the car moves along the arc, by the chord R(psi + dpsi / 2) [v_x, v_y]
    t sinc(dpsi / 2) (exact for this motion; the straight line when v_psi = 0)."""
    x = np.asarray(state, dtype=float)
    turn = x[DI.VPSI] * seconds
    mid = x[DI.PSI] + turn / 2
    chord = seconds * np.sinc(turn / (2 * np.pi))  # sin(turn / 2) / (turn / 2) times t
    c, s = np.cos(mid), np.sin(mid)
    out = x.copy()
    out[DI.X] += chord * (c * x[DI.VX] - s * x[DI.VY])
    out[DI.Y] += chord * (s * x[DI.VX] + c * x[DI.VY])
    out[DI.PSI] += turn
    return out
