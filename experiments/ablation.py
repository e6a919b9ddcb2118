"""The ablation: from the paper's algorithm taken literally to our defaults, one change at a
time, each measured in closed loop on ``paper-lap`` (lap time, lateral error, sideslip) and
``paper-obstacles`` (collisions, mean speed), next to the ``qss-tracker`` baseline.

Every step keeps what the steps before it changed, so a row measures its change on top of
all earlier ones; the last step is :class:`experiments.comparison.Setup`'s defaults. Fixed
in every row (not part of the ablation): our planner weights (w_o = 1e4), the per-stage
obstacle parabolas, the identified envelope, and the bicycle's lateral steering bound.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace

from experiments.comparison import run_planner
from experiments.scenario import load_scenario
from experiments.setup import Setup, paper_setup


def ablation_steps() -> list[tuple[str, Setup]]:
    """(label, setup) from the paper's algorithm to our defaults, one change per step."""
    setup = paper_setup()
    steps = [("paper-faithful", setup)]

    def add(label: str, **changes) -> None:
        nonlocal setup
        horizon = changes.pop("horizon", {})
        setup = replace(setup, horizon=replace(setup.horizon, **horizon), **changes)
        steps.append((label, setup))

    add("+ plan stitching (pitfall 1)", stitching=True)
    add("+ spline reference, longer window (pitfall 5)", horizon={"reference": "spline", "window": "extended"})  # fmt: skip
    add("+ kappa_max from the path (pitfall 3)", horizon={"kappa_source": "path"})
    add("+ v_max from the envelope's beta", horizon={"lateral_limit": "envelope"})
    add("+ per-stage speed targets (pitfall 4)", stage_speed_bounds=True)
    add("+ friction-circle cap (pitfall 2)", friction_cap=True)
    add("+ driven-axle cap (pitfall 48)", driven_axle_cap=True)
    add("+ Stanley tracking controller", controller="stanley")
    add("+ road bounds in the MPCs", horizon={"road_bounds": True})
    add("+ parabolas opened to the swerve", horizon={"swerve_parabolas": True})
    add("+ obstacles left behind dropped, shared sides (pitfall 47)", horizon={"drop_passed": True, "shared_sides": True})  # fmt: skip
    add("+ passing line (pitfall 49)", horizon={"passing_line": True})
    add("+ swerve zones from where the car is (pitfall 50)", horizon={"swerve_moves": True})
    add("+ stall escape", stall_escape=True)
    add("+ point mass, not eq. (7) (pitfall 29)", point_mass=True)
    add("+ safety guard (= defaults)", safety_guard=True)
    return steps


@dataclass(frozen=True)
class AblationRow:
    """One step for one planner: its paper-lap and paper-obstacles outcomes."""

    step: str
    planner: str
    lap_end: str  # end reason on paper-lap
    lap_time_s: float
    lap_ratio_to_qss: float | None
    lap_ratio_to_tracker: float | None  # to the qss-tracker's lap time (Stanley, same run)
    lateral_rms_m: float
    lateral_max_m: float
    max_sideslip_deg: float
    obstacles_end: str
    collisions: int
    obstacles_mean_speed_mps: float


def _run(job: tuple[str, str, Setup]):
    scenario, planner, setup = job
    return run_planner(load_scenario(scenario), planner, setup=setup)[1]


def run_ablation(planners: list[str], workers: int = 2) -> list[AblationRow]:
    """Every step of :func:`ablation_steps` for each planner on both scenarios (in
    ``workers`` processes), plus the qss-tracker's lap with our defaults."""
    steps = ablation_steps()
    jobs = [("paper-lap", "qss-tracker", Setup())]
    for _, setup in steps:
        for planner in planners:
            jobs += [("paper-lap", planner, setup), ("paper-obstacles", planner, setup)]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        summaries = list(pool.map(_run, jobs))
    tracker, results = summaries[0], iter(summaries[1:])
    rows = []
    for label, _ in steps:
        for planner in planners:
            lap, obstacles = next(results), next(results)
            finished = lap.end_reason == "finished"
            rows.append(
                AblationRow(
                    step=label,
                    planner=planner,
                    lap_end=lap.end_reason,
                    lap_time_s=lap.sim_time_s,
                    lap_ratio_to_qss=lap.lap_time_ratio_to_qss,
                    lap_ratio_to_tracker=lap.sim_time_s / tracker.sim_time_s if finished else None,
                    lateral_rms_m=lap.lateral_error_rms_m,
                    lateral_max_m=lap.lateral_error_max_m,
                    max_sideslip_deg=lap.max_sideslip_deg,
                    obstacles_end=obstacles.end_reason,
                    collisions=obstacles.collisions,
                    obstacles_mean_speed_mps=obstacles.mean_speed_mps,
                )
            )
    return rows


def ablation_table(rows: list[AblationRow]) -> str:
    """The ablation as a Markdown table (README "Ablation")."""

    def ratio(value: float | None) -> str:
        return "-" if value is None else f"{value:.3f}"

    lines = [
        "| step | planner | paper-lap end | lap / QSS | lap / qss-tracker | lateral RMS m | lateral max m | max sideslip deg | paper-obstacles end | collisions | mean speed m/s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.step} | {r.planner} | {r.lap_end} ({r.lap_time_s:.1f} s) | {ratio(r.lap_ratio_to_qss)} "
            f"| {ratio(r.lap_ratio_to_tracker)} | {r.lateral_rms_m:.3f} | {r.lateral_max_m:.3f} "
            f"| {r.max_sideslip_deg:.1f} | {r.obstacles_end} | {r.collisions} | {r.obstacles_mean_speed_mps:.2f} |"
        )
    return "\n".join(lines)


def rows_to_json(rows: list[AblationRow]) -> list[dict]:
    return [asdict(r) for r in rows]
