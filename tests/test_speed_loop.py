"""The speed loop's friction-circle cap (docs/design.md, pitfall 2; pitfall 34 for its 1 m/s^2
of braking at the limit)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from controllers.speed_loop import SpeedLoop, SpeedLoopGains
from sim.plant import N_STATES, S
from sim.vehicle import GRAVITY, VehicleParams

GAINS = SpeedLoopGains()


class _Asks:
    """A plan that asks for ``accel`` m/s^2 at the car's own speed (no speed error)."""

    def __init__(self, speed: float, accel: float):
        self.speed, self.accel = speed, accel

    def sample(self, time):
        return np.zeros(2), 0.0, self.speed, self.accel


def _state(speed: float, lateral_accel: float) -> np.ndarray:
    state = np.zeros(N_STATES)
    state[S.VX] = speed
    state[S.YAW_RATE] = lateral_accel / speed
    return state


@given(
    mu=st.floats(0.3, 1.2),
    lateral_share=st.floats(0.0, 1.3),
    asked=st.floats(-15.0, 15.0),
)
def test_the_command_stays_in_the_friction_circle_but_for_a_little_braking(
    mu, lateral_share, asked
):
    """With lateral acceleration a_y = v_x r, the command is the asked one clipped to
    [-max(sqrt(L^2 - a_y^2), 1 m/s^2), sqrt(L^2 - a_y^2)], L = 0.95 mu g (0 under the root
    beyond the circle): drive never leaves the circle, and braking of 1 m/s^2 is always
    there, at the limit too."""
    limit = GAINS.friction_margin * mu * GRAVITY
    lateral = lateral_share * limit
    loop = SpeedLoop(VehicleParams(), mu)
    command, _ = loop.command(_state(20.0, lateral), _Asks(20.0, asked), 0.0)
    left = np.sqrt(max(limit**2 - lateral**2, 0.0))
    lowest = -max(left, GAINS.limit_braking)
    assert abs(command - np.clip(asked, lowest, left)) < 1e-9


def test_at_the_grip_limit_the_car_may_still_brake_a_little():
    """Cornering at the whole friction circle leaves no drive and 1 m/s^2 of braking."""
    mu = 0.7
    loop = SpeedLoop(VehicleParams(), mu)
    at_limit = _state(15.0, GAINS.friction_margin * mu * GRAVITY)
    braking, _ = loop.command(at_limit, _Asks(15.0, -8.0), 0.0)
    driving, _ = loop.command(at_limit, _Asks(15.0, 3.0), 0.0)
    assert abs(braking + GAINS.limit_braking) < 1e-9
    assert abs(driving) < 1e-6
