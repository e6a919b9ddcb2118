"""The 9-DoF plant against physics: static loads, braking, cornering limit, load transfer."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.plant import BRAKES, N_INPUTS, Plant, PlantStateError, S, U
from sim.tire import pure_lateral, pure_longitudinal
from sim.vehicle import GRAVITY, VehicleParams, split_torques


@pytest.fixture(scope="module")
def plant():
    return Plant()


def test_static_loads_sum_to_weight_with_axle_split(plant):
    v = plant.vehicle
    out = plant.outputs(plant.rolling_state(0.0), np.zeros(N_INPUTS))
    assert out.fz.sum() == pytest.approx(v.mass * GRAVITY, rel=1e-9)
    front = v.mass * GRAVITY * v.cg_to_rear / (v.cg_to_front + v.cg_to_rear)
    assert out.fz[0] + out.fz[1] == pytest.approx(front, rel=1e-9)
    assert out.fz[0] == pytest.approx(out.fz[1]) and out.fz[2] == pytest.approx(out.fz[3])


def test_car_at_rest_stays_at_rest(plant):
    state = plant.step(plant.rolling_state(0.0), np.zeros(N_INPUTS), 1000)
    assert np.max(np.abs(state)) < 1e-9


def test_constant_speed_coasting_goes_straight(plant):
    state = plant.step(plant.rolling_state(20.0), np.zeros(N_INPUTS), 1000)
    assert state[S.Y] == pytest.approx(0.0, abs=1e-6)
    assert 19.0 < state[S.VX] < 20.0  # air drag and tire shifts slow it a little
    assert state[S.X] == pytest.approx(19.7, abs=0.3)


def test_full_braking_stops_within_friction_distance(plant):
    v = plant.vehicle
    inputs = np.zeros(N_INPUTS)
    inputs[list(BRAKES)] = v.max_brake_torque  # every wheel locks
    state = plant.rolling_state(25.0)
    for _ in range(1000):
        state = plant.step(state, inputs, 10)
        if state[S.VX] < 0.05:
            break
    # Locked wheels slide at slip ratio -1: the tire's sliding friction at the static loads.
    fz = np.repeat(np.array(v.static_axle_loads()) / 2, 2)
    mu_eff = np.sum(-pure_longitudinal(-1.0, fz, v.tire)) / (v.mass * GRAVITY)
    expected = 25.0**2 / (2 * mu_eff * GRAVITY)
    assert state[S.X] == pytest.approx(expected, rel=0.10)
    assert abs(state[S.Y]) < 0.5


def _drive_on_circle(plant, radius, ramp=0.15, duration=120.0):
    """Hold a circle with a simple steering law while speed ramps up; return max steady a_y."""
    v = plant.vehicle
    centre = np.array([0.0, radius])
    state = plant.rolling_state(8.0)
    best_ay, t = 0.0, 0.0
    while t < duration:
        rel = state[[S.X, S.Y]] - centre
        error = np.hypot(*rel) - radius  # > 0 outside the circle
        tangent = np.arctan2(rel[1], rel[0]) + np.pi / 2
        sideslip = np.arctan2(state[S.VY], state[S.VX])
        heading_error = np.angle(np.exp(1j * (state[S.PSI] + sideslip - tangent)))
        inputs = np.zeros(N_INPUTS)
        inputs[U.STEER] = np.clip(v.wheelbase / radius + 0.08 * error - heading_error, -0.6, 0.6)
        speed = state[S.VX]
        drag_torque = 0.5 * v.air_density * v.drag_area * speed**2 * v.wheel_radius
        torque = max(800.0 * (8.0 + ramp * t - speed) + drag_torque, 0.0)
        inputs[U.DRIVE_RL] = inputs[U.DRIVE_RR] = torque / 2
        state = plant.step(state, inputs, 10)
        t += 0.01
        if abs(error) > 3.0:
            break
        if abs(error) < 1.0 and abs(sideslip) < 0.08:
            best_ay = max(best_ay, state[S.VX] * state[S.YAW_RATE])
    return best_ay


def test_steady_cornering_reaches_tire_friction_limit(plant):
    v = plant.vehicle
    # Friction limit: the peak D_y = |mu_y| F_z of each tire at its static load (half the
    # peak-to-peak of the pure-slip curve, free of the S_Vy offset that left and right cancel).
    fz = np.repeat(np.array(v.static_axle_loads()) / 2, 2)
    alpha = np.linspace(-0.5, 0.5, 10001)
    peak_fy = [np.ptp(pure_lateral(alpha, load, v.tire)) / 2 for load in fz]
    lateral_limit = np.sum(peak_fy) / v.mass
    best_ay = _drive_on_circle(plant, radius=40.0)
    assert best_ay == pytest.approx(lateral_limit, rel=0.15)


def test_left_turn_loads_right_wheels_and_rolls_left_side_up(plant):
    inputs = np.zeros(N_INPUTS)
    inputs[U.STEER] = 0.05
    state = plant.step(plant.rolling_state(15.0), inputs, 2000)
    out = plant.outputs(state, inputs)
    assert state[S.YAW_RATE] > 0
    assert out.fz[1] > out.fz[0] and out.fz[3] > out.fz[2]
    assert state[S.ROLL] > 0


def test_braking_loads_the_front(plant):
    v = plant.vehicle
    drive, brake = split_torques(v, 0.0, 2500.0, 20.0 / v.wheel_radius)
    inputs = np.concatenate([drive, brake, [0.0]])
    state = plant.step(plant.rolling_state(20.0), inputs, 500)
    out = plant.outputs(state, inputs)
    assert out.fz[0] + out.fz[1] > v.static_axle_loads()[0] * 1.05
    assert state[S.PITCH] > 0
    assert out.ax < -3.0


def test_accelerating_loads_the_rear(plant):
    v = plant.vehicle
    drive, brake = split_torques(v, 1500.0, 0.0, 10.0 / v.wheel_radius)
    inputs = np.concatenate([drive, brake, [0.0]])
    state = plant.step(plant.rolling_state(10.0), inputs, 500)
    out = plant.outputs(state, inputs)
    assert out.fz[2] + out.fz[3] > v.static_axle_loads()[1] * 1.03
    assert out.ax > 2.0


def test_drivetrain_limits_torque_and_power():
    v = VehicleParams()
    drive, brake = split_torques(v, 1e5, 1e5, 100.0)
    assert drive[:2].sum() == 0 and drive.sum() == pytest.approx(
        min(v.max_drive_torque, v.max_power / 100)
    )
    assert brake.max() <= v.max_brake_torque
    drive, brake = split_torques(v, 0.0, 1000.0, 10.0)
    assert brake[:2].sum() == pytest.approx(660.0) and brake[2:].sum() == pytest.approx(340.0)


def test_non_finite_state_is_rejected_with_its_name(plant):
    state = plant.rolling_state(10.0)
    state[S.VY] = np.nan
    with pytest.raises(PlantStateError, match="VY"):
        plant.step(state, np.zeros(N_INPUTS))
    with pytest.raises(PlantStateError, match="shape"):
        plant.step(np.zeros(3), np.zeros(N_INPUTS))


@given(
    speed=st.floats(0.0, 50.0),
    lateral=st.floats(-0.2, 0.2),
    yaw_rate=st.floats(-1.0, 1.0),
    steer=st.floats(-0.6, 0.6),
    drive=st.floats(0.0, 1540.0),
    brake=st.floats(0.0, 12000.0),
    spin=st.floats(0.5, 1.5),
)
def test_bounded_inputs_never_produce_nan(
    plant, speed, lateral, yaw_rate, steer, drive, brake, spin
):
    v = plant.vehicle
    state = plant.rolling_state(speed, lateral_speed=lateral * speed)
    state[S.YAW_RATE] = yaw_rate
    state[[S.OMEGA_FL, S.OMEGA_FR, S.OMEGA_RL, S.OMEGA_RR]] *= spin
    d, b = split_torques(v, drive, brake, state[S.OMEGA_RL])
    inputs = np.concatenate([d, b, [steer]])
    for _ in range(20):
        state = plant.step(state, inputs, 50)
    assert np.all(np.isfinite(state))
    assert np.all(np.isfinite(plant.outputs(state, inputs).fz))
