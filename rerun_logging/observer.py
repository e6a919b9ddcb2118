"""``RerunObserver``: every closed-loop step to a Rerun recording passed in (no global state).

Logged (entity paths):

- ``world/reference``, ``world/road_edges`` (static): the path and lines ``road_half_width``
  m to each side; ``world/obstacles``: the obstacle circles (static when none moves, else
  where they stand at each replanning).
- Per replanning step, on the ``plan_step`` sequence and the ``sim_time`` timeline:
  ``world/plan`` (the plan's positions, one strip per plan), ``world/reference_fit`` (the
  request's p_X, p_Y over the fit window), ``world/parabolas`` (each relevant obstacle's
  parabola), ``solver/solve_time_ms``, ``solver/iterations``, ``solver/cost/<term>``,
  ``speed/v_max`` (the paper's one bound), ``speed/stage_target`` (the MPC's target for its
  next stage: the per-stage speed target), ``solver/envelope_usage`` (max over the plan of (u_x/alpha)^2 +
  (u_y/beta)^2, double-integrator and point-mass plans), ``world/rejected`` (the plans the safety guard
  rejected for that request, one strip each), ``solver/rejected`` (how many) and a ``log``
  text line for each failure, fallback, rejected plan (with its reason) and emergency plan.
- Per controller step (sent as columns when the run ends, which keeps the overhead low):
  ``world/car`` (the footprint outline, one strip per step), ``world/trace`` and
  ``world/target`` (the point the steering law steers toward: the CoG's projection on the
  plan's path for Stanley, the plan's position 0.2 s ahead for the paper's controller);
  ``speed/vx``, ``speed/target``, ``errors/lateral``, ``steering/angle``, ``steering/rate``,
  ``tires/kappa/<wheel>``, ``tires/alpha/<wheel>``, ``tires/fz/<wheel>``.

Logging only reads the records: it cannot change a run's results.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from closed_loop.runner import StepRecord
from nearlimit.obstacles import CircleObstacle
from nearlimit.path import ReferencePath
from sim.plant import S
from sim.vehicle import VehicleParams

logger = logging.getLogger(__name__)

WHEELS = ("fl", "fr", "rl", "rr")


def default_blueprint() -> rrb.Blueprint:
    """Bird's-eye view beside the time series, grouped: speed, errors, tires, solver."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="world", name="bird's-eye view"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="speed", name="speed"),
                rrb.TimeSeriesView(origin="errors", name="errors"),
                rrb.TimeSeriesView(origin="steering", name="steering"),
                rrb.Tabs(
                    rrb.TimeSeriesView(origin="tires/kappa", name="slip ratio"),
                    rrb.TimeSeriesView(origin="tires/alpha", name="slip angle"),
                    rrb.TimeSeriesView(origin="tires/fz", name="normal load"),
                ),
                rrb.Tabs(
                    rrb.TimeSeriesView(origin="solver", name="solver"),
                    rrb.TextLogView(origin="log", name="log"),
                ),
            ),
            column_shares=[3, 2],
        )
    )


class RerunObserver:
    """Closed-loop observer (``run_closed_loop(observers=[...])``); call :meth:`close` at the end."""

    def __init__(
        self,
        recording: rr.RecordingStream,
        path: ReferencePath,
        obstacles: tuple[CircleObstacle, ...] = (),
        vehicle: VehicleParams | None = None,
        road_half_width: float = 5.0,  # m, the scenario's half_width
    ):
        self.rec = recording
        self.vehicle = vehicle or VehicleParams()
        self.plan_step = 0
        self._rows: list[tuple] = []
        self._outlines: list[np.ndarray] = []
        self._targets: list[np.ndarray] = []
        self.obstacles = tuple(obstacles)
        self._log_static(path, obstacles, road_half_width)

    def _log_static(self, path: ReferencePath, obstacles, half_width: float) -> None:
        self.rec.log("world/reference", rr.LineStrips2D([path.xy], colors=[[0, 0, 0]]), static=True)
        edges = [
            path.offset_point(path.s, np.full_like(path.s, side * half_width))
            for side in (1.0, -1.0)
        ]
        self.rec.log(
            "world/road_edges", rr.LineStrips2D(edges, colors=[[140, 140, 140]]), static=True
        )
        if obstacles and not any(o.moving for o in obstacles):
            self._log_obstacles(0.0, static=True)

    def _log_obstacles(self, time: float, static: bool = False) -> None:
        centres = [o.centre_at(time) for o in self.obstacles]
        radii = [[o.radius, o.radius] for o in self.obstacles]
        self.rec.log(
            "world/obstacles",
            rr.Ellipses2D(centers=centres, half_sizes=radii, colors=[[255, 140, 0]]),
            static=static,
        )

    def __call__(self, record: StepRecord) -> None:
        x = record.state
        o = record.outputs
        _, _, v_target, _ = record.plan.sample(record.time)
        self._targets.append(record.control.target)
        self._rows.append(
            (
                record.time,
                x[S.X],
                x[S.Y],
                x[S.VX],
                v_target,
                record.lateral_error,
                record.control.inputs[-1],
                record.control.steer_rate,
                *o.kappa,
                *o.alpha,
                *o.fz,
            )
        )
        self._outlines.append(self._footprint(x))
        if record.new_plan:
            self._log_plan(record)

    def _footprint(self, x: np.ndarray) -> np.ndarray:
        hl, hw = self.vehicle.length / 2, self.vehicle.width / 2
        corners = np.array([[hl, hw], [hl, -hw], [-hl, -hw], [-hl, hw], [hl, hw]])
        c, s = np.cos(x[S.PSI]), np.sin(x[S.PSI])
        return corners @ np.array([[c, s], [-s, c]]) + x[[S.X, S.Y]]

    def _log_plan(self, record: StepRecord) -> None:
        rec, plan, request = self.rec, record.plan, record.request
        rec.set_time("sim_time", duration=record.time)
        rec.set_time("plan_step", sequence=self.plan_step)
        self.plan_step += 1
        rec.log("world/plan", rr.LineStrips2D([plan.xy], colors=[[30, 120, 230]]))
        sigma = np.linspace(*request.fit_window, 60)
        rec.log(
            "world/reference_fit",
            rr.LineStrips2D([np.column_stack(request.reference(sigma))], colors=[[0, 180, 90]]),
        )
        strips = [p.boundary(np.linspace(-15, 15, 31)) for p in request.obstacles]
        rec.log("world/parabolas", rr.LineStrips2D(strips, colors=[[220, 60, 60]]))
        rec.log("solver/solve_time_ms", rr.Scalars(record.solve_wall_time * 1e3))
        rec.log("solver/iterations", rr.Scalars(float(plan.iterations)))
        for name, value in plan.cost_terms.items():
            rec.log(f"solver/cost/{name}", rr.Scalars(float(value)))
        rec.log("speed/v_max", rr.Scalars(request.v_max))
        if plan.speed_target.size:
            rec.log("speed/stage_target", rr.Scalars(float(plan.speed_target[0])))
        if plan.model in ("double-integrator", "point-mass") and plan.controls.shape[1] == 2:
            env = request.envelope
            usage = (plan.controls[:, 0] / env.alpha) ** 2 + (plan.controls[:, 1] / env.beta) ** 2
            rec.log("solver/envelope_usage", rr.Scalars(float(usage.max())))
        if any(o.moving for o in self.obstacles):
            self._log_obstacles(record.time)
        rec.log("solver/rejected", rr.Scalars(float(len(plan.rejected))))
        rec.log(
            "world/rejected",
            rr.LineStrips2D([p.xy for p, _ in plan.rejected], colors=[[200, 40, 200]]),
        )
        for _, reason in plan.rejected:
            rec.log("log", rr.TextLog(f"t = {record.time:.2f} s: rejected: {reason}", level="WARN"))
        if plan.emergency:
            rec.log("log", rr.TextLog(f"t = {record.time:.2f} s: emergency plan", level="ERROR"))
        elif not plan.success or plan.fallback:
            rec.log(
                "log",
                rr.TextLog(f"t = {record.time:.2f} s: {plan.status}: {plan.message}", level="WARN"),
            )

    def close(self) -> None:
        """Send the per-step series as columns."""
        if not self._rows:
            return
        rows = np.array(self._rows)
        times = rr.TimeColumn("sim_time", duration=rows[:, 0])
        names = ["speed/vx", "speed/target", "errors/lateral", "steering/angle", "steering/rate"]
        names += [f"tires/{q}/{w}" for q in ("kappa", "alpha", "fz") for w in WHEELS]
        for i, name in enumerate(names):
            self.rec.send_columns(
                name, indexes=[times], columns=rr.Scalars.columns(scalars=rows[:, 3 + i])
            )
        self.rec.send_columns(
            "world/trace", indexes=[times], columns=rr.Points2D.columns(positions=rows[:, 1:3])
        )
        self.rec.send_columns(
            "world/target",
            indexes=[times],
            columns=rr.Points2D.columns(positions=np.array(self._targets)),
        )
        outlines = np.array(self._outlines)
        self.rec.send_columns(
            "world/car",
            indexes=[times],
            columns=rr.LineStrips2D.columns(strips=list(outlines)).partition([1] * len(outlines)),
        )


def save_recording(recording: rr.RecordingStream, path: str | Path) -> bool:
    """Point ``recording`` at ``path`` with the default blueprint; False (and a warning) when
    the file cannot be written, so that the run goes on without it."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        recording.save(path, default_blueprint=default_blueprint())
        return True
    except (OSError, RuntimeError, ValueError) as err:
        logger.warning(
            "cannot write the Rerun recording %s: %s; the run goes on without it", path, err
        )
        return False
