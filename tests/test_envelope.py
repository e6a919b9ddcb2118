"""The acceleration envelope: paper preset, friction scaling, margins, files, identification."""

from dataclasses import replace

import numpy as np
import pytest
from envelope_margins import radius_by_margins

from identification.fit import (
    DIRECTIONS,
    boundary_share_inside,
    fit_envelope,
    hull_radius,
    region_radius,
)
from identification.sampling import IdentificationConfig, hold_time_study, sample_accelerations
from nearlimit.envelope import (
    AccelerationEnvelope,
    EnvelopeError,
    envelope_preset,
    identified_envelope,
    paper_envelope,
)
from sim.vehicle import GRAVITY, VehicleParams

PAPER = paper_envelope()


def test_paper_preset_holds_the_papers_numbers():
    assert (PAPER.alpha, PAPER.beta, PAPER.gamma) == (9.4, 9.0, 0.56)
    assert PAPER.a_min(0.0) == pytest.approx(-9.3)
    assert PAPER.a_min(20.0) == pytest.approx(-9.3 - 0.013 * 20 + 0.00072 * 400)
    assert PAPER.a_max(20.0) == pytest.approx(4.3 - 0.009 * 20)
    assert PAPER.margins(np.array([0.0, 0.0]), 10.0)[1] == pytest.approx(15.3)


def test_friction_scales_force_terms_not_gamma_or_slopes():
    wet = PAPER.scaled(0.5)
    assert (wet.alpha, wet.beta) == pytest.approx((4.7, 4.5))
    assert wet.polygon_b == pytest.approx((7.65, 7.65))
    assert wet.a_min(15.0) == pytest.approx(0.5 * PAPER.a_min(15.0))
    assert wet.a_max(15.0) == pytest.approx(0.5 * PAPER.a_max(15.0))
    assert wet.gamma == PAPER.gamma and wet.polygon_a == PAPER.polygon_a
    assert wet.mu_ref == 0.5
    assert wet.scaled(1.0) == PAPER


def test_margins_are_negative_exactly_where_violated():
    controls = np.array(
        [
            [0.0, 0.0],  # inside everything
            [0.0, 9.5],  # outside the ellipse (beta = 9)
            [4.0, 5.0],  # polygon: 2.6 * 4 + 5 = 15.4 > 15.3
            [-9.5, 0.0],  # below a_min and outside the ellipse
            [4.3, 0.0],  # above a_max(10) = 4.21
        ]
    )
    m = PAPER.margins(controls, 10.0)
    assert m.shape == (5, len(PAPER.margin_names))
    assert np.all(m[0] > 0)
    assert m[1, 0] < 0 and np.all(m[1, 1:] > 0)
    assert m[2, 1] == pytest.approx(-0.1) and m[2, 0] > 0
    assert m[3, 0] < 0 and m[3, 3] < 0
    assert m[4, 4] == pytest.approx(4.21 - 4.3)


def test_envelope_file_round_trip(tmp_path):
    path = tmp_path / "env.json"
    PAPER.save(path)
    back = AccelerationEnvelope.load(path)
    assert back == PAPER and back.metadata == PAPER.metadata


def test_bad_envelope_files_are_named(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"alpha": 9.0}')
    with pytest.raises(EnvelopeError, match=r"broken\.json: missing fields"):
        AccelerationEnvelope.load(path)
    path.write_text("not json")
    with pytest.raises(EnvelopeError, match="cannot read envelope file"):
        AccelerationEnvelope.load(path)
    with pytest.raises(EnvelopeError, match="unknown envelope preset"):
        envelope_preset("wet")


def test_shipped_envelope_loads_and_matches_its_metadata():
    env = identified_envelope()
    assert envelope_preset("identified") == env
    meta = env.metadata
    assert env.mu_ref == 1.0 and meta["mu"] == 1.0
    assert meta["samples"] == meta["samples_per_speed"] * len(meta["speeds"])
    assert meta["seed"] == 0 and "BMW 320i" in meta["vehicle"]


# Fresh samples of the plant for the shipped envelope, drawn with another seed than its
# identification's (0) at speeds halfway between its grid speeds (5, 10, ... 40 m/s), where
# a_min(v0) and a_max(v0) are the fit's interpolating polynomials, not its per-speed cuts.
FRESH = IdentificationConfig(speeds=(12.5, 22.5, 32.5), samples_per_speed=400, chunk=400, seed=1)
# The share of the envelope's area that must lie inside the fresh samples' convex hull.
# 400 uniform samples reach the plant's set less far than the 2500 per speed the envelope
# was fitted to, mostly in the combined braking-and-cornering directions: measured at these
# speeds for seeds 1-6 and 11-16, 0.0-4.1 % of the envelope's area lies outside the fresh
# hull (so the 5 % allowed), and 7.0-15.9 % of the envelope 10 % larger does.
AREA_INSIDE = 0.95


def _region_radius(envelope: AccelerationEnvelope, speed: float) -> np.ndarray:
    """The envelope's boundary along the 720 directions of identification.fit."""
    return radius_by_margins(envelope, speed, DIRECTIONS)


def _area_share_inside(region: np.ndarray, hull: np.ndarray) -> float:
    """Share of the region's area inside the hull: both are star-shaped about the origin, so
    their intersection has radius min(region, hull) along each direction."""
    return float(np.sum(np.minimum(region, hull) ** 2) / np.sum(region**2))


def test_shipped_envelope_lies_inside_fresh_samples_of_the_plant():
    """The inner-approximation property on samples the envelope was not fitted to; the
    envelope 10 % larger (everything force-like times 1.1: the shipped one at mu = 1.1)
    must fail the same check at every speed, or the check would have no power. (A single
    constraint 10 % too large, beta alone say, is about what 400 samples fall short by: the
    check does not resolve it at every speed.)"""
    samples = sample_accelerations(FRESH, workers=1)
    env = identified_envelope()
    # the shapes fitted to the samples, without the braking rows fitted to the car's g-g-v
    # (identification.braking), which make the shipped envelope smaller still
    sampled_fit = replace(env, polygon_a=env.polygon_a[:2], polygon_b=env.polygon_b[:2])
    larger = sampled_fit.scaled(1.1)
    for speed in FRESH.speeds:
        m = samples.at_speed(speed)
        assert m.sum() == FRESH.samples_per_speed
        hull = hull_radius(np.column_stack([samples.ax[m], samples.ay[m]]))
        region, larger_region = _region_radius(env, speed), _region_radius(larger, speed)
        fitted_region = _region_radius(sampled_fit, speed)
        assert larger_region == pytest.approx(1.1 * fitted_region, rel=1e-9)  # 10 % everywhere
        assert _area_share_inside(fitted_region, hull) >= AREA_INSIDE, speed
        assert _area_share_inside(region, hull) >= AREA_INSIDE, speed
        assert _area_share_inside(larger_region, hull) < AREA_INSIDE, speed


@pytest.fixture(scope="module")
def small_identification():
    config = IdentificationConfig(speeds=(5.0, 15.0, 30.0), samples_per_speed=60, chunk=30, seed=7)
    samples = sample_accelerations(config, workers=1)
    return config, samples, fit_envelope(samples)


def test_identified_envelope_is_an_inner_approximation_of_its_samples(small_identification):
    _, samples, fit = small_identification
    e = fit.envelope
    for speed in (5.0, 15.0, 30.0):
        m = samples.at_speed(speed)
        hull = hull_radius(np.column_stack([samples.ax[m], samples.ay[m]]))
        region = region_radius(
            e.alpha,
            e.beta,
            e.polygon_a[0][0],
            e.polygon_b[0],
            a_min=e.a_min(speed),
            a_max=e.a_max(speed),
        )
        assert boundary_share_inside(region, hull) >= 0.99
    assert all(p.boundary_inside >= 0.99 for p in fit.per_speed)


def test_identified_semi_axes_are_near_the_tire_limit(small_identification):
    _, _, fit = small_identification
    mu_g = 1.0 * GRAVITY
    assert fit.envelope.alpha == pytest.approx(mu_g, rel=0.25)
    assert fit.envelope.beta == pytest.approx(mu_g, rel=0.25)


def test_identified_a_max_respects_the_drivetrain(small_identification):
    _, _, fit = small_identification
    v = VehicleParams()
    for speed in (5.0, 15.0, 30.0):
        torque_limit = v.max_drive_torque / v.wheel_radius / v.mass
        power_limit = v.max_power / (v.mass * speed)
        assert fit.envelope.a_max(speed) <= min(torque_limit, power_limit) + 1e-9


def test_same_seed_same_envelope(small_identification):
    config, samples, fit = small_identification
    again = sample_accelerations(config, workers=2)
    assert np.array_equal(again.ax, samples.ax) and np.array_equal(again.yaw_acc, samples.yaw_acc)
    assert fit_envelope(again).envelope == fit.envelope
    other = sample_accelerations(
        IdentificationConfig(speeds=(5.0,), samples_per_speed=10, seed=8), workers=1
    )
    assert not np.allclose(other.ax, samples.ax[samples.at_speed(5.0)][:10])


def test_hold_time_settles_within_one_percent():
    study = hold_time_study()
    assert max(study.values()) < 0.01
