"""The benchmark's recorded requests: rows recorded in closed loop rebuild the requests the
closed loop planned on (so the end-to-end time measures the real replanning step)."""

import numpy as np

from experiments.bench import BenchCase, prepare_recorded, record_closed_loop_requests
from nearlimit.envelope import identified_envelope


def test_closed_loop_rows_rebuild_the_requests_the_run_planned_on():
    """A random scenario with moving obstacles, 3 s in closed loop: each recorded row, placed
    and prepared again, gives the run's own request (same s0, reference fit, speed bound,
    obstacles where they stood at that time)."""
    seen = []
    rows = record_closed_loop_requests(
        ("random-moving:6",),
        per_scenario=1000,
        time_limit=3.0,
        observe_request=lambda row, request: seen.append((row, request)),
    )
    assert len(rows) == len(seen) == 30
    case, envelope = BenchCase.of("random-moving:6"), identified_envelope()
    assert case.moving, "the scenario must hold a moving obstacle for this test"
    for row, original in seen:
        rebuilt = prepare_recorded(row, case, envelope)
        assert rebuilt.s0 == original.s0 and rebuilt.v_max == original.v_max
        np.testing.assert_array_equal(rebuilt.ref_x.coeffs, original.ref_x.coeffs)
        np.testing.assert_array_equal(rebuilt.ref_y.coeffs, original.ref_y.coeffs)
        assert rebuilt.obstacle_sigma == original.obstacle_sigma
        assert rebuilt.obstacles == original.obstacles
