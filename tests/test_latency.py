"""Planning latency in the closed loop (closed_loop.latency): the prediction, the rounding,
when plans take over, and the bad inputs."""

import argparse
import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from closed_loop.latency import MEASURED, predicted_state, takeover_delay
from closed_loop.runner import RunConfig, run_closed_loop
from experiments.cli import options
from experiments.planners import make_planner
from experiments.scenario import load_scenario
from experiments.sweep_file import SweepError, parse_sweep
from nearlimit.envelope import identified_envelope
from nearlimit.planning import DI
from sim.plant import S

ENV = identified_envelope()


def _integrated(state: np.ndarray, seconds: float) -> np.ndarray:
    """Constant body velocity and yaw rate integrated numerically (the independent reference)."""
    vx, vy, yaw_rate = state[DI.VX], state[DI.VY], state[DI.VPSI]

    def rates(_, y):
        c, s = np.cos(y[2]), np.sin(y[2])
        return [c * vx - s * vy, s * vx + c * vy, yaw_rate]

    end = solve_ivp(rates, (0.0, seconds), state[:3], rtol=1e-11, atol=1e-11).y[:, -1]
    return np.concatenate([end, state[3:]])


@given(
    st.floats(-3.2, 3.2),
    st.floats(0.0, 45.0),
    st.floats(-3.0, 3.0),
    st.floats(-1.5, 1.5),
    st.floats(0.0, 0.3),
)
def test_predicted_state_moves_at_constant_body_velocity_and_yaw_rate(psi, vx, vy, yaw_rate, dt):
    state = np.array([12.0, -4.0, psi, vx, vy, yaw_rate])
    np.testing.assert_allclose(predicted_state(state, dt), _integrated(state, dt), atol=1e-8)


def test_predicted_state_without_yaw_rate_is_the_straight_line():
    state = np.array([1.0, 2.0, 0.5, 20.0, 1.0, 0.0])
    out = predicted_state(state, 0.1)
    expected = state[:2] + 0.1 * np.array(
        [20 * np.cos(0.5) - np.sin(0.5), 20 * np.sin(0.5) + np.cos(0.5)]
    )
    np.testing.assert_allclose(out[:2], expected, atol=1e-12)
    assert out[DI.PSI] == 0.5 and np.array_equal(out[3:], state[3:])


@pytest.mark.parametrize(
    "seconds, expected", [(0.0, 0.0), (0.05, 0.05), (0.0123, 0.02), (0.1, 0.1), (0.1001, 0.11)]
)
def test_takeover_delay_rounds_up_to_the_controller_period(seconds, expected):
    assert takeover_delay(seconds, 0.01) == pytest.approx(expected, abs=1e-12)


class _Recorder:
    """A planner that records the requests it is given."""

    def __init__(self, inner):
        self.inner, self.name, self.requests = inner, inner.name, []

    def reset(self):
        self.inner.reset()

    def plan(self, request):
        self.requests.append(request)
        return self.inner.plan(request)


def _run(latency: float | str, stitching: bool = True, time_limit: float = 2.0):
    scenario = load_scenario("paper-lap")
    planner = _Recorder(make_planner("qss-tracker", ENV, scenario=scenario))
    records = []
    result = run_closed_loop(
        planner,
        scenario.path,
        ENV,
        scenario.mu,
        scenario.start_speed,
        config=RunConfig(time_limit=time_limit, latency=latency, stitching=stitching),
        observers=(records.append,),
        half_width=scenario.half_width,
    )
    return result, planner.requests, records


def test_a_latent_plan_takes_over_at_its_request_time_from_the_plan_it_replaces():
    result, requests, records = _run(0.05, time_limit=1.93)
    takeovers = [r for r in records if r.new_plan]
    # The first plan is solved before the run starts; every later one is requested at a
    # replanning tick (k * 0.1 s) for 0.05 s later, and takes over then.
    assert [round(r.time, 6) for r in takeovers] == [0.0] + [
        round(0.1 * k + 0.05, 6) for k in range(1, len(takeovers))
    ]
    assert len(requests) == result.plans + 1  # 1.9 s's was under way at the end
    for before, record in itertools.pairwise(takeovers):
        assert record.request.time == pytest.approx(record.time, abs=1e-9)
        assert record.plan.t[0] == pytest.approx(record.time, abs=1e-9)
        # stitched: the new plan starts where the plan it replaces is at the takeover time
        xy, heading, speed, _ = before.plan.sample(record.time)
        np.testing.assert_allclose(record.request.state[:2], xy, atol=1e-9)
        assert record.request.state[DI.PSI] == pytest.approx(heading, abs=1e-9)
        assert record.request.state[DI.VX] == pytest.approx(speed, abs=1e-9)
        # until then the car tracked the plan before it
        between = [r for r in records if record.time - 0.05 <= r.time < record.time]
        assert between and all(r.plan is before.plan for r in between)
    np.testing.assert_allclose(result.latencies[1:], 0.05, atol=1e-12)
    assert result.latencies[0] == 0.0 and result.replans_skipped == 0


def test_an_unstitched_request_starts_from_the_measured_state_carried_forward():
    _, requests, records = _run(0.03, stitching=False)
    by_time = {round(r.time, 6): r for r in records}
    for request in requests[1:]:
        made = by_time[round(request.time - 0.03, 6)]  # the step the request was made at
        measured = made.state[[S.X, S.Y, S.PSI, S.VX, S.VY, S.YAW_RATE]]
        np.testing.assert_allclose(request.state, _integrated(measured, 0.03), atol=1e-8)


def test_a_latency_above_the_replanning_period_skips_the_ticks_it_spans():
    result, _, records = _run(0.15)
    times = [round(r.time, 6) for r in records if r.new_plan]
    # requests at 0.1, 0.3, 0.5, ... (the ticks at 0.2, 0.4, ... come while one is under way)
    assert times[:4] == [0.0, 0.25, 0.45, 0.65]
    assert result.replans_skipped == len(times) - 1  # one between each pair of takeovers


def test_measured_latency_is_each_solve_rounded_up_to_the_controller_period():
    result, _, _ = _run(MEASURED)
    later = result.latencies[1:]
    assert np.all(later >= 0.01 - 1e-12)  # a solve takes some time: at least one period
    steps = later / 0.01
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert np.all(later >= np.ceil(result.solve_times[1:] / 0.01 - 1e-9) * 0.01 - 1e-12)


@pytest.mark.parametrize("bad", [-0.01, float("nan"), float("inf"), "soon", True])
def test_a_bad_latency_is_refused_naming_it(bad):
    with pytest.raises(ValueError, match="latency must be"):
        RunConfig(latency=bad)


def test_the_latency_option_and_sweep_key_parse_and_refuse():
    assert options.latency("0.05") == 0.05 and options.latency("measured") == MEASURED
    for bad in ("-1", "later"):
        with pytest.raises(argparse.ArgumentTypeError, match="seconds >= 0"):
            options.latency(bad)

    def setup_with(latency):
        data = {"scenarios": ["paper-lap"], "planners": ["nlp"], "setup": {"latency": latency}}
        return parse_sweep(data, "s.toml").setups[0].setup

    assert setup_with(0.05).latency == 0.05 and setup_with(MEASURED).latency == MEASURED
    for bad in (-0.1, "soon", True):
        with pytest.raises(SweepError, match=r"s\.toml.*latency must be"):
            setup_with(bad)
