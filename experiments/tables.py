"""The tables the command line prints, as fixed-width text."""

from __future__ import annotations

from closed_loop.summary import RunSummary


def summary_table(summaries: list[RunSummary]) -> str:
    """The comparison table (the paper's Table II and more) as fixed-width text: per planner
    the end, lap time and its ratios to the QSS lap and to the car's limit lap, mean speed,
    lateral error, obstacle clearance and collisions, failed solves, solve times, sideslip, road departures, unsafe
    plans driven, plans the safety guard rejected and its emergency plans."""
    header = f"{'planner':<20}{'end':>10}{'lap s':>8}{'/QSS':>7}{'/limit':>7}{'mean v':>8}{'lat RMS':>9}{'lat max':>9}{'clear m':>9}{'coll':>6}{'fail':>6}{'med ms':>8}{'p95 ms':>8}{'slip deg':>9}{'off rd':>7}{'unsafe':>7}{'reject':>7}{'emerg':>6}"
    rows = [header]
    for s in summaries:
        ratio = (
            f"{s.lap_time_ratio_to_qss:7.2f}"
            if s.lap_time_ratio_to_qss is not None
            else f"{'-':>7}"
        )
        to_limit = (
            f"{s.lap_time_ratio_to_limit:7.2f}"
            if s.lap_time_ratio_to_limit is not None
            else f"{'-':>7}"
        )
        clear = (
            f"{s.min_obstacle_clearance_m:9.2f}"
            if s.min_obstacle_clearance_m is not None
            else f"{'-':>9}"
        )
        rows.append(
            f"{s.planner:<20}{s.end_reason:>10}{s.sim_time_s:8.1f}{ratio}{to_limit}{s.mean_speed_mps:8.2f}{s.lateral_error_rms_m:9.3f}{s.lateral_error_max_m:9.3f}"
            f"{clear}{s.collisions:6d}{s.plan_failures:6d}{s.solve_time_ms['median']:8.2f}{s.solve_time_ms['p95']:8.2f}{s.max_sideslip_deg:9.1f}"
            f"{s.road_departures:7d}{s.unsafe_plans_driven:7d}{s.plans_rejected:7d}{s.emergency_plans:6d}"
        )
    return "\n".join(rows)
