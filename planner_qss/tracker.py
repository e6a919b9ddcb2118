"""The practitioner's baseline planner: the QSS speed profile along the reference path."""

from __future__ import annotations

import numpy as np

from nearlimit.envelope import AccelerationEnvelope
from nearlimit.path import ReferencePath
from nearlimit.planning import Plan, PlanRequest
from nearlimit.qss import qss_profile


class QssTracker:
    """The practitioner's baseline planner: the QSS profile scaled by ``factor`` along the
    reference path itself (not the fits), from the car's current speed.

    Over the horizon, the planned speed accelerates from v0 at a_max(v0) until it meets
    ``factor`` times the QSS profile, then follows it (which already brakes for the curves
    ahead). It does **not** avoid obstacles: with obstacles in the request its plans say so
    in ``Plan.message``, and a comparison counts its collisions.
    """

    model = "path"

    def __init__(
        self,
        path: ReferencePath,
        envelope: AccelerationEnvelope,
        factor: float = 0.95,
        name: str = "qss-tracker",
        substeps: int = 10,
    ):
        if not 0 < factor <= 1:
            raise ValueError(f"qss-tracker factor must be in (0, 1], got {factor}")
        self.path = path
        self.envelope = envelope
        self.factor = factor
        self.name = name
        self.substeps = substeps
        self.profile = qss_profile(path, envelope, start_speed=np.inf)

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def plan(self, request: PlanRequest) -> Plan:
        dt = request.step / self.substeps
        s, v = request.s0, max(request.v0, 0.0)
        a_max = request.a_max
        s_list, v_list = [s], [v]
        for _ in range(request.steps):
            for _ in range(self.substeps):
                target = self.factor * float(self.profile.speed_at(min(s, self.path.length)))
                v_new = (
                    min(v + a_max * dt, target)
                    if v <= target
                    else max(target, v + request.a_min * dt)
                )
                s += 0.5 * (v + v_new) * dt
                v = v_new
            s_list.append(s)
            v_list.append(v)
        s_arr, speed = np.array(s_list), np.array(v_list)
        heading = self.path.heading_at(s_arr)
        xy = self.path.extended_offset_point(s_arr)
        message = "qss-tracker ignores obstacles" if request.obstacles else ""
        return Plan(
            t=request.time + request.step * np.arange(request.steps + 1),
            xy=xy,
            heading=heading,
            speed=speed,
            accel=np.diff(speed) / request.step,
            sigma=s_arr - request.s0,
            states=np.zeros((request.steps + 1, 0)),
            controls=np.zeros((request.steps, 0)),
            model=self.model,
            success=True,
            status="qss",
            message=message,
            s0=request.s0,
        )
