"""Algorithm 1: closest point, reference fits, curvature, v_max, relevant obstacles."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from experiments.reference_fits import worst_fit_error
from nearlimit.envelope import paper_envelope
from nearlimit.horizon import GRAVITY, STAGE_BRAKING_SHARE, HorizonConfig, prepare_request
from nearlimit.obstacles import CircleObstacle, place_obstacle
from nearlimit.path import Arc, ReferencePath, Straight, paper_path

PATH = paper_path()
ENVELOPE = paper_envelope()
PAPER_CONFIG = HorizonConfig(reference="poly", window="paper", kappa_source="fit")


def _state_on_path(path, s, speed, offset=0.0):
    xy = path.offset_point(s, offset)
    return np.array([xy[0], xy[1], float(path.heading_at(s)), speed, 0.0, 0.0])


def _worst_fit_error(config, speed):
    return worst_fit_error(PATH, config, speed)


@pytest.mark.parametrize("speed", [5.0, 10.0, 20.0, 30.0])
def test_spline_reference_stays_within_2_cm_of_the_paper_path(speed):
    assert _worst_fit_error(HorizonConfig(), speed) <= 0.02


def test_paper_quintic_fit_error_grows_with_speed():
    # The paper's single fifth-order polynomial: measured, README "Reference fits".
    slow, fast = _worst_fit_error(PAPER_CONFIG, 5.0), _worst_fit_error(PAPER_CONFIG, 20.0)
    assert slow < 0.06
    assert fast > 10 * slow


def test_quintic_is_exact_on_a_straight():
    path = ReferencePath.from_segments([Straight(200.0)], start_heading=0.4)
    request = prepare_request(
        _state_on_path(path, 50.0, 20.0), path, ENVELOPE, 1.0, config=PAPER_CONFIG
    )
    sigma = np.linspace(0, 60, 50)
    px, py = request.reference(sigma)
    truth = path.position(50.0 + sigma)
    assert np.allclose(px, truth[:, 0], atol=1e-6) and np.allclose(py, truth[:, 1], atol=1e-6)


@given(radius=st.floats(10.0, 200.0), speed=st.floats(2.0, 35.0), mu=st.floats(0.3, 1.2))
def test_v_max_follows_algorithm_1_on_a_circle(radius, speed, mu):
    path = ReferencePath.from_segments([Arc(radius, 2.5)])
    s0 = 0.2 * path.length
    paper = prepare_request(
        _state_on_path(path, s0, speed),
        path,
        ENVELOPE,
        mu,
        s_hint=s0,
        config=HorizonConfig(lateral_limit="paper"),
    )
    envelope = ENVELOPE.scaled(mu)
    expected = min(speed + envelope.a_max(speed) * 3.0, np.sqrt(mu * GRAVITY * radius))
    assert paper.kappa_max == pytest.approx(1 / radius, rel=1e-6)
    assert paper.v_max == pytest.approx(expected, rel=1e-6)
    # The default bounds the lateral acceleration by the envelope's beta instead of mu g.
    request = prepare_request(_state_on_path(path, s0, speed), path, ENVELOPE, mu, s_hint=s0)
    assert request.v_max == pytest.approx(
        min(speed + envelope.a_max(speed) * 3.0, np.sqrt(envelope.beta * radius)), rel=1e-6
    )
    assert request.a_max == pytest.approx(mu * (4.3 - 0.009 * speed))


def test_fit_curvature_is_inflated_where_a_straight_meets_the_hairpin():
    # docs/design.md, pitfall 3: the quintic's curvature exceeds the path's; "path" is the default.
    s0 = 460.0  # 14 m before the R = 10 m half circle
    state = _state_on_path(PATH, s0, 15.0)
    from_path = prepare_request(state, PATH, ENVELOPE, 1.0, s_hint=s0)
    from_fit = prepare_request(state, PATH, ENVELOPE, 1.0, s_hint=s0, config=PAPER_CONFIG)
    assert from_path.kappa_max == pytest.approx(0.1, rel=1e-6)
    assert from_fit.kappa_max > 1.5 * from_path.kappa_max


def test_closest_point_and_lateral_offset_of_the_state():
    request = prepare_request(
        _state_on_path(PATH, 100.0, 12.0, offset=0.7), PATH, ENVELOPE, 1.0, s_hint=95.0
    )
    assert request.s0 == pytest.approx(100.0, abs=1e-3)
    px, py = request.reference(0.0)
    assert np.hypot(px - request.state[0], py - request.state[1]) == pytest.approx(0.7, abs=0.01)


def test_extended_window_covers_an_accelerating_plan_and_paper_window_does_not():
    state = _state_on_path(PATH, 10.0, 10.0)
    extended = prepare_request(state, PATH, ENVELOPE, 1.0, s_hint=10.0)
    paper = prepare_request(state, PATH, ENVELOPE, 1.0, s_hint=10.0, config=PAPER_CONFIG)
    assert paper.fit_window == pytest.approx((0.0, 30.0))
    # (v0 + a_max T / 2) T + 5 = (10 + 4.21 * 1.5) * 3 + 5
    assert extended.fit_window[1] == pytest.approx((10 + (4.3 - 0.09) * 1.5) * 3 + 5)
    assert extended.fit_window[0] == pytest.approx(-2.0)


def test_low_speed_horizon_has_a_minimum_length():
    request = prepare_request(
        _state_on_path(PATH, 10.0, 0.5), PATH, ENVELOPE, 1.0, config=PAPER_CONFIG
    )
    assert request.fit_window[1] == pytest.approx(HorizonConfig().min_length)


def test_horizon_past_the_end_continues_straight():
    s0 = PATH.length - 5.0
    request = prepare_request(_state_on_path(PATH, s0, 20.0), PATH, ENVELOPE, 1.0, s_hint=s0)
    px, py = request.reference(40.0)
    end, h = PATH.xy[-1], PATH.heading[-1]
    assert np.hypot(px - (end[0] + 35 * np.cos(h)), py - (end[1] + 35 * np.sin(h))) < 0.02


def test_relevant_obstacles_are_those_in_the_window_nearest_first():
    placed = [
        place_obstacle(CircleObstacle(*PATH.offset_point(s, 0.4), 1.0), PATH)
        for s in (150.0, 30.0, 60.0, 18.0, 12.0)
    ]
    request = prepare_request(
        _state_on_path(PATH, 20.0, 10.0), PATH, ENVELOPE, 1.0, obstacles=tuple(placed), s_hint=20.0
    )
    centres = [p.centre for p in request.obstacles]
    expected = [placed[3].parabola.centre, placed[1].parabola.centre, placed[2].parabola.centre]
    assert centres == expected  # 18 m (2 m behind, within reach), 30 m, 60 m; 150 m is too far
    # 12 m, 8 m behind: farther than its radius, the car's half diagonal and the safety
    # distance for the whole horizon, so left behind: no planner sees it, the guard checks it.
    assert request.passed_circles == (placed[4].obstacle,)
    assert request.obstacle_circles == tuple(placed[i].obstacle for i in (3, 1, 2))


def test_an_obstacle_that_catches_up_is_not_left_behind():
    """8 m behind the car and moving at 12 m/s: within reach of where the car stands before
    3 s (the rule assumes the car may stop), so the planners keep seeing it."""
    mover = CircleObstacle(*PATH.offset_point(12.0, 0.4), 1.0, vx=12.0)
    placed = place_obstacle(mover, PATH)
    request = prepare_request(
        _state_on_path(PATH, 20.0, 10.0), PATH, ENVELOPE, 1.0, obstacles=(placed,), s_hint=20.0
    )
    assert request.obstacle_circles == (mover,) and request.passed_circles == ()


def test_request_is_immutable():
    request = prepare_request(_state_on_path(PATH, 20.0, 10.0), PATH, ENVELOPE, 1.0)
    with pytest.raises(ValueError):
        request.state[0] = 1.0
    with pytest.raises(AttributeError):
        request.v_max = 3.0


def test_non_finite_state_is_named():
    state = _state_on_path(PATH, 20.0, 10.0)
    state[3] = np.nan
    with pytest.raises(ValueError, match="VX"):
        prepare_request(state, PATH, ENVELOPE, 1.0)
    with pytest.raises(ValueError, match="mu must be > 0"):
        prepare_request(_state_on_path(PATH, 20.0, 10.0), PATH, ENVELOPE, 0.0)


def test_stage_speed_bounds_follow_the_qss_profile_and_brake_in_time_for_the_curve():
    from nearlimit.horizon import stage_speed_bounds
    from nearlimit.qss import qss_profile

    path = ReferencePath.from_segments([Straight(80.0), Arc(15.0, np.pi)])
    request = prepare_request(_state_on_path(path, 20.0, 14.0), path, ENVELOPE, 1.0, s_hint=20.0)
    assert np.all(stage_speed_bounds(request, None) == request.v_max)
    sigma = np.linspace(0.0, 80.0, request.steps + 1)
    v_accel = request.v0 + request.a_max * request.horizon
    # With full braking the bounds are the QSS profile of the whole path (an independent
    # computation over 0.1 m samples), capped by the paper's v0 + a_max T, up to the
    # request's speed-limit samples: the curve may start up to one sample early, never late.
    full = stage_speed_bounds(request, sigma, braking_share=1.0)
    qss = qss_profile(path, request.envelope, start_speed=np.inf, spacing=0.1)
    spacing = request.speed_limit_sigma[1]
    upper = np.minimum(v_accel, qss.speed_at(request.s0 + sigma[1:]))
    lower = np.minimum(v_accel, qss.speed_at(request.s0 + sigma[1:] + spacing))
    assert np.all(full <= upper * 1.001) and np.all(full >= lower * 0.999)
    # The default keeps a share of the braking grip (1 - STAGE_BRAKING_SHARE): it reaches the
    # curve speed at the curve (60 m ahead) and never asks for more than STAGE_BRAKING_SHARE
    # |a_min(v)| between stages.
    bounds = stage_speed_bounds(request, sigma)
    assert bounds[-1] == pytest.approx(np.sqrt(request.envelope.beta * 15.0), rel=1e-3)
    assert np.all(bounds <= full + 1e-9) and np.all(bounds <= v_accel + 1e-9)
    decel = STAGE_BRAKING_SHARE * np.abs(request.envelope.a_min(bounds[:-1]))
    assert np.all(bounds[:-1] ** 2 <= (bounds[1:] ** 2 + 2 * decel * np.diff(sigma[1:])) * 1.01)


def test_near_an_obstacle_in_a_curve_the_swerve_and_the_curve_share_the_grip():
    """In a swerve zone the targets stay below sqrt((1 - share) beta R) (closed form); on
    the same curve without the obstacle they reach sqrt(beta R) times the speed factor."""
    from nearlimit.horizon import stage_speed_bounds
    from nearlimit.swerve import SWERVE_SHARE

    radius = 40.0
    path = ReferencePath.from_segments([Straight(30.0), Arc(radius, np.pi)])
    obstacle = place_obstacle(CircleObstacle(*path.offset_point(60.0, 0.3), 1.0), path)
    state = _state_on_path(path, 30.0, 14.0)
    clear = prepare_request(state, path, ENVELOPE, 1.0, (), s_hint=30.0)
    near = prepare_request(state, path, ENVELOPE, 1.0, (obstacle,), s_hint=30.0)
    sigma = np.linspace(0.0, 45.0, near.steps + 1)
    beta = near.envelope.beta
    shared = np.sqrt((1.0 - SWERVE_SHARE) * beta * radius)
    # From the curve's start (5 m ahead) to the obstacle (30 m ahead, 0.3 m left of the path).
    in_curve = (sigma[1:] >= 5.0) & (sigma[1:] <= 30.0)
    assert np.all(stage_speed_bounds(near, sigma)[in_curve] <= shared * 1.001)
    free = stage_speed_bounds(clear, sigma)[in_curve]
    assert np.min(free) > 1.2 * shared  # the cap is the obstacle's, not the curve's


def test_the_paper_switches_hide_the_road_and_keep_the_placed_parabolas():
    """road_bounds=False: the planners see no road edge; swerve_parabolas=False: each
    obstacle's parabola as placed (the paper), where the defaults open it to the speed."""
    obstacle = place_obstacle(CircleObstacle(40.0, 0.5, 1.0), PATH)
    state = _state_on_path(PATH, 10.0, 25.0)
    ours = prepare_request(state, PATH, ENVELOPE, 1.0, (obstacle,), road_half_width=4.0)
    paper = prepare_request(
        state,
        PATH,
        ENVELOPE,
        1.0,
        (obstacle,),
        road_half_width=4.0,
        config=HorizonConfig(road_bounds=False, swerve_parabolas=False),
    )
    assert ours.road_half_width == 4.0 and paper.road_half_width == np.inf
    assert paper.obstacles[0] == obstacle.parabola
    assert ours.obstacles[0].width_coefficient < obstacle.parabola.width_coefficient  # opened


def test_a_moving_obstacles_parabola_is_opened_for_the_closing_speed():
    """A car at 16 m/s behind an obstacle moving the same way at 4.4 m/s: its parabola opens
    to eq. (1) of nearlimit.swerve at 11.6 m/s, c = share beta / (4 11.6^2); the same
    obstacle standing still, to c at 16 m/s."""
    from nearlimit.obstacles import PathMotion
    from nearlimit.swerve import SWERVE_SHARE

    path = ReferencePath.from_segments([Straight(400.0)])
    beta = ENVELOPE.scaled(1.0).beta
    for motion, closing in ((PathMotion(path, 40.0, 0.3, 4.4), 11.6), (None, 16.0)):
        obstacle = CircleObstacle(40.0, 0.3, 0.8, along=motion)
        placed = place_obstacle(obstacle, path)
        request = prepare_request(_state_on_path(path, 0.0, 16.0), path, ENVELOPE, 1.0, (placed,))
        (parabola,) = request.obstacles
        expected = SWERVE_SHARE * beta / (4.0 * closing**2)
        assert parabola.width_coefficient == pytest.approx(expected, rel=1e-9)


def test_in_a_swerve_zone_the_targets_brake_at_the_swerves_share():
    """Braking for a curve past an obstacle: where the car may be swerving the targets brake
    at no more than SWERVE_BRAKING_SHARE |a_min(v)| between samples (an upper bound on the
    backward pass), which the same request without the obstacle exceeds (it brakes at
    STAGE_BRAKING_SHARE there)."""
    from nearlimit.horizon import stage_speed_profile
    from nearlimit.swerve import SWERVE_BRAKING_SHARE, swerve_zones

    path = ReferencePath.from_segments([Straight(60.0), Arc(15.0, np.pi)])
    obstacle = place_obstacle(CircleObstacle(*path.offset_point(55.0, 0.3), 1.0), path)
    state = _state_on_path(path, 0.0, 25.0)
    near = prepare_request(state, path, ENVELOPE, 1.0, (obstacle,))
    clear = prepare_request(state, path, ENVELOPE, 1.0, ())
    zone = swerve_zones(near)
    assert zone.any() and not zone.all()

    def decelerations(request):
        v, ds = stage_speed_profile(request), np.diff(request.speed_limit_sigma)
        a_min = np.abs(request.envelope.a_min(v[1:]))
        return (v[:-1] ** 2 - v[1:] ** 2) / (2 * ds * a_min)  # share of |a_min| used

    both = zone[:-1] & zone[1:]
    assert np.all(decelerations(near)[both] <= SWERVE_BRAKING_SHARE + 1e-9)
    assert np.max(decelerations(clear)[both]) > SWERVE_BRAKING_SHARE + 0.1
    assert np.max(decelerations(clear)) <= STAGE_BRAKING_SHARE + 1e-9


def _beside(path, s_obstacle: float, s_car: float, speed: float):
    """Requests with an obstacle at ``s_obstacle`` (0.3 m left of the path, radius 1 m) and
    the car at ``s_car`` 0.2 m past its vertex on the passing side, and without it."""
    obstacle = place_obstacle(CircleObstacle(*path.offset_point(s_obstacle, 0.3), 1.0), path)
    on_path = prepare_request(_state_on_path(path, s_car, speed), path, ENVELOPE, 1.0, (obstacle,))
    (parabola,) = on_path.obstacles
    state = _state_on_path(path, s_car, speed, 0.3 + parabola.side * (parabola.vertex_offset + 0.2))
    beside = prepare_request(state, path, ENVELOPE, 1.0, (obstacle,), s_hint=s_car)
    return beside, prepare_request(state, path, ENVELOPE, 1.0, (), s_hint=s_car)


def test_beside_an_obstacle_in_a_curve_the_curve_has_the_whole_grip():
    """No move left (docs/design.md pitfall 50): the targets in the curve are the clear
    road's, above sqrt((1 - share) beta R), where a car on the path gets the shared grip."""
    from nearlimit.horizon import stage_speed_profile
    from nearlimit.swerve import SWERVE_SHARE, swerve_zones

    radius = 40.0
    path = ReferencePath.from_segments([Straight(30.0), Arc(radius, np.pi)])
    beside, clear = _beside(path, 60.0, 30.0, 14.0)
    sigma = beside.speed_limit_sigma
    in_curve = (sigma >= 5.0) & (sigma <= 30.0)
    shared = np.sqrt((1.0 - SWERVE_SHARE) * beside.envelope.beta * radius)
    assert not swerve_zones(beside).any() and swerve_zones(beside, from_car=False).any()
    profile = stage_speed_profile(beside)
    assert np.min(profile[in_curve]) > 1.2 * shared
    assert np.allclose(profile[in_curve], stage_speed_profile(clear)[in_curve], rtol=1e-9)


def test_beside_an_obstacle_the_targets_still_brake_at_the_swerves_share():
    """Braking for a hairpin past an obstacle the car is beside already: no grip zone, but
    the targets brake at no more than SWERVE_BRAKING_SHARE |a_min| near it, which the clear
    road exceeds (pitfall 44's hairpin; pitfall 50)."""
    from nearlimit.horizon import stage_speed_profile
    from nearlimit.swerve import SWERVE_BRAKING_SHARE, swerve_zones

    path = ReferencePath.from_segments([Straight(60.0), Arc(15.0, np.pi)])
    beside, clear = _beside(path, 55.0, 0.0, 25.0)
    near = swerve_zones(beside, from_car=False)
    assert not swerve_zones(beside).any() and near.any()

    def decelerations(request):
        v, ds = stage_speed_profile(request), np.diff(request.speed_limit_sigma)
        return (v[:-1] ** 2 - v[1:] ** 2) / (2 * ds * np.abs(request.envelope.a_min(v[1:])))

    both = near[:-1] & near[1:]
    assert np.all(decelerations(beside)[both] <= SWERVE_BRAKING_SHARE + 1e-9)
    assert np.max(decelerations(clear)[both]) > SWERVE_BRAKING_SHARE + 0.1


def test_the_cars_reach_brakes_to_a_stop_and_accelerates():
    from nearlimit.horizon import _car_reach

    reach = _car_reach(10.0, 2.0, -5.0, np.array([0.0, 1.0, 3.0]))
    # braking at 5 m/s^2 stops after 2 s, 10 m; accelerating at 2 m/s^2 covers 10 t + t^2
    assert reach == pytest.approx(np.array([[0.0, 0.0], [7.5, 11.0], [10.0, 39.0]]))


def test_obstacles_side_by_side_share_a_side_in_the_request_and_keep_their_order():
    """Two obstacles 1 m apart along a straight, 0.4 m left and 0.6 m right of it: each on
    its own would be passed between them; in the request both are passed on one side, and
    the request's parabolas, arc lengths and circles stay in the same order."""
    placed = tuple(
        place_obstacle(CircleObstacle(*PATH.offset_point(s, offset), 0.7), PATH)
        for s, offset in ((41.0, -0.6), (40.0, 0.4))
    )
    state = _state_on_path(PATH, 10.0, 10.0, offset=1.0)
    shared = prepare_request(state, PATH, ENVELOPE, 1.0, placed, s_hint=10.0, road_half_width=5.0)
    own = prepare_request(
        state,
        PATH,
        ENVELOPE,
        1.0,
        placed,
        s_hint=10.0,
        road_half_width=5.0,
        config=HorizonConfig(shared_sides=False),
    )
    assert [p.side for p in own.obstacles] == [-1, 1]  # nearest first: 40 m, then 41 m
    assert [p.side for p in shared.obstacles] == [1, 1]  # the car is left of the path
    assert shared.obstacle_circles == (placed[1].obstacle, placed[0].obstacle)
    assert shared.obstacle_sigma == pytest.approx((30.0, 31.0))
    assert [p.centre for p in shared.obstacles] == [p.centre for p in own.obstacles]
