"""The paper's low-level lateral controller (section V): a PID on the look-ahead error.

The position predicted tau = 0.2 s ahead, X_hat = X + tau v_x cos(psi_hat),
Y_hat = Y + tau v_x sin(psi_hat), psi_hat = psi + tau r / 2 (the paper prints cos in Y_hat by
a typo), is compared with the plan's position at t + tau; a PID on the lateral part of that
error (along the car's left normal) gives the steering angle.

Gains were chosen by a sweep on the paper's path with the real-time double-integrator planner
(README "Closed loop"): the smallest proportional gain that kept the lateral error below
0.5 m on the first half circle, derivative for damping, a small integral.
:mod:`controllers.stanley` holds the default geometric tracking controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.speed_loop import LowLevelController
from nearlimit.planning import Plan
from sim.plant import S


@dataclass(frozen=True)
class PaperControllerGains:
    """Gains of the paper's look-ahead lateral PID (see module docstring)."""

    look_ahead: float = 0.2  # s, tau
    lateral_kp: float = 0.5  # rad per m
    lateral_ki: float = 0.1  # rad per (m s)
    lateral_kd: float = 0.05  # rad per (m/s)
    integral_limit: float = 2.0  # m s, anti-windup bound on the lateral integral


class PaperController(LowLevelController):
    """The paper's low-level controller: the speed loop and the look-ahead lateral PID."""

    name = "paper"
    gains_type = PaperControllerGains

    def _reset_lateral(self) -> None:
        self.lateral_integral = 0.0
        self.last_lateral_error: float | None = None

    def lateral(
        self, state: np.ndarray, plan: Plan, time: float
    ) -> tuple[float, float, np.ndarray]:
        """(steering angle before rate limiting, look-ahead lateral error, the plan's position
        at t + tau), paper section V."""
        g = self.gains
        tau = g.look_ahead
        psi_hat = state[S.PSI] + tau * state[S.YAW_RATE] / 2
        predicted = np.array(
            [
                state[S.X] + tau * state[S.VX] * np.cos(psi_hat),
                state[S.Y] + tau * state[S.VX] * np.sin(psi_hat),
            ]
        )
        target, _, _, _ = plan.sample(time + tau)
        normal = np.array([-np.sin(psi_hat), np.cos(psi_hat)])
        error = float((target - predicted) @ normal)
        self.lateral_integral = float(
            np.clip(
                self.lateral_integral + error * self.period, -g.integral_limit, g.integral_limit
            )
        )
        last = self.last_lateral_error
        rate = 0.0 if last is None else (error - last) / self.period
        self.last_lateral_error = error
        steer = g.lateral_kp * error + g.lateral_ki * self.lateral_integral + g.lateral_kd * rate
        return steer, error, target
