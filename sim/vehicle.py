"""Vehicle parameters and the drivetrain's torque limits.

Default car: the BMW 320i of the CommonRoad vehicle models (vehicle 2, "parameters_vehicle2",
CommonRoad vehicle models documentation, 2020), with the 205/60R15 tire of Pacejka 2006
Table A3.1. Drivetrain and aero figures are ours, chosen for a 120 kW rear-drive saloon.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from numerics.constants import GRAVITY
from sim.tire_params import TireParams, default_tire


@dataclass(frozen=True)
class VehicleParams:
    """Parameters of the 9-DoF plant (paper Table I notations in comments)."""

    mass: float = 1093.3  # kg, M_T, CommonRoad vehicle 2 (m)
    yaw_inertia: float = 1791.6  # kg m^2, I_z, CommonRoad vehicle 2 (I_z)
    roll_inertia: float = 207.3  # kg m^2, I_x, CommonRoad vehicle 2 (I_Phi_s)
    pitch_inertia: float = 1565.8  # kg m^2, I_y, CommonRoad vehicle 2 (I_y_s)
    cg_to_front: float = 1.156  # m, l_f, CommonRoad vehicle 2 (a)
    cg_to_rear: float = 1.423  # m, l_r, CommonRoad vehicle 2 (b)
    cg_height: float = 0.575  # m, Z, CommonRoad vehicle 2 (h_s)
    track_front: float = 1.387  # m, 2 l_w at the front, CommonRoad vehicle 2 (T_f)
    track_rear: float = 1.364  # m, 2 l_w at the rear, CommonRoad vehicle 2 (T_r)
    spring_front: float = 24453.0  # N/m per wheel, k_s, CommonRoad vehicle 2 (K_sf)
    spring_rear: float = 19636.0  # N/m per wheel, CommonRoad vehicle 2 (K_sr)
    damper_front: float = 1786.0  # N s/m per wheel, d_s, CommonRoad vehicle 2 (K_sdf)
    damper_rear: float = 1649.0  # N s/m per wheel, CommonRoad vehicle 2 (K_sdr)
    wheel_inertia: float = 1.7  # kg m^2, I_r, CommonRoad vehicle 2 (I_y_w)
    length: float = 4.508  # m, body length, CommonRoad vehicle 2 (l)
    width: float = 1.61  # m, body width, CommonRoad vehicle 2 (w)
    max_drive_torque: float = 1540.0  # N m at the wheels in total: about 4.5 m/s^2 at low speed
    max_power: float = 120e3  # W at the wheels
    max_brake_torque: float = 3000.0  # N m per wheel
    brake_front_share: float = 0.66  # share of the brake torque on the front axle
    drag_area: float = 0.6  # m^2, C_d A
    air_density: float = 1.2  # kg/m^3
    max_steer: float = 0.6  # rad, front wheel angle (CommonRoad vehicle 2 steering limit ~0.91)
    max_steer_rate: float = 12.0  # rad/s, the paper's section V steering rate
    tire: TireParams = field(default_factory=default_tire)  # Pacejka 2006 Table A3.1

    @property
    def wheelbase(self) -> float:
        """l_f + l_r, m."""
        return self.cg_to_front + self.cg_to_rear

    @property
    def wheel_radius(self) -> float:
        """Effective rolling radius r_w, m: the tire's unloaded radius (no vertical tire model)."""
        return self.tire.unloaded_radius

    def static_axle_loads(self) -> tuple[float, float]:
        """Static (front, rear) axle loads at rest on flat ground, N."""
        weight = self.mass * GRAVITY
        return weight * self.cg_to_rear / self.wheelbase, weight * self.cg_to_front / self.wheelbase

    def wheel_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """Wheel contact points in the body frame, order FL, FR, RL, RR: (x (4,), y (4,)), m."""
        lwf, lwr = self.track_front / 2, self.track_rear / 2
        x = np.array([self.cg_to_front, self.cg_to_front, -self.cg_to_rear, -self.cg_to_rear])
        y = np.array([lwf, -lwf, lwr, -lwr])
        return x, y


def drive_torque_limit(vehicle: VehicleParams, rear_wheel_speed: float) -> float:
    """Largest total drive torque at the wheels, N m: the torque cap and P / omega (power)."""
    omega = max(abs(rear_wheel_speed), 1e-3)
    return min(vehicle.max_drive_torque, vehicle.max_power / omega)


def split_torques(
    vehicle: VehicleParams, drive_torque: float, brake_torque: float, rear_wheel_speed: float
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel torques from total drive and brake requests, respecting the drivetrain.

    drive_torque: N m in total, rear-wheel drive, split equally, clipped to
    [0, :func:`drive_torque_limit`] (no engine braking); brake_torque: N m in total (>= 0),
    split ``brake_front_share`` front / rest rear, each wheel clipped to ``max_brake_torque``.
    Returns (drive (4,), brake (4,)) in wheel order FL, FR, RL, RR.
    """
    drive = float(np.clip(drive_torque, 0.0, drive_torque_limit(vehicle, rear_wheel_speed)))
    brake = max(float(brake_torque), 0.0)
    front = min(brake * vehicle.brake_front_share / 2, vehicle.max_brake_torque)
    rear = min(brake * (1 - vehicle.brake_front_share) / 2, vehicle.max_brake_torque)
    return np.array([0.0, 0.0, drive / 2, drive / 2]), np.array([front, front, rear, rear])
