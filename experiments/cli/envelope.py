"""``nearlimit envelope identify``: the double integrator's acceleration envelope, identified
by random sampling of the plant."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path


def _cmd_envelope_identify(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from experiments.envelope_figures import plot_all
    from identification.braking import fit_braking_rows
    from identification.fit import fit_envelope
    from identification.sampling import IdentificationConfig, sample_accelerations
    from limit.lap import ggv_for
    from nearlimit import __version__
    from sim.vehicle import VehicleParams

    defaults = IdentificationConfig()
    per_speed = max(args.samples // len(defaults.speeds), 1)
    config = IdentificationConfig(samples_per_speed=per_speed, seed=args.seed)
    vehicle = VehicleParams()
    total = per_speed * len(config.speeds)
    with tqdm(total=total, unit="sample", desc="sampling the plant") as bar:
        samples = sample_accelerations(
            config, vehicle, mu=args.mu, workers=args.workers, progress=bar.update
        )
    metadata = {
        "vehicle": "BMW 320i (CommonRoad vehicle 2), sim.vehicle.VehicleParams defaults",
        "tire_file": "sim/data/pacejka2006_205_60R15.tir",
        "mu": args.mu,
        "samples": total,
        "samples_per_speed": per_speed,
        "seed": args.seed,
        "hold_time_s": config.hold_time,
        "average_window_s": config.average_window,
        "lateral_speed_ratio": config.lateral_speed_ratio,
        "package_version": __version__,
    }
    fit = fit_envelope(samples, mu=args.mu, metadata=metadata)
    fit.envelope.metadata["fit_per_speed"] = [
        {"speed": p.speed, "boundary_inside": p.boundary_inside, "area_covered": p.area_covered}
        for p in fit.per_speed
    ]
    fit.envelope.metadata["gamma_r2"] = fit.gamma_r2
    fit = replace(
        fit, envelope=fit_braking_rows(fit.envelope, ggv_for(args.mu), max(config.speeds))
    )
    e = fit.envelope
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    e.save(out)
    rows = "   ".join(
        f"{a:+.2f} u_x {c:+.2f} u_y <= {b:.2f}"
        for (a, c), b in zip(e.polygon_a, e.polygon_b, strict=True)
    )
    print(f"alpha {e.alpha:.2f}  beta {e.beta:.2f} m/s^2   polygon {rows}")
    print("a_min(v0) = " + " + ".join(f"{c:+.5f} v0^{i}" for i, c in enumerate(e.a_min_coeffs)))
    print("a_max(v0) = " + " + ".join(f"{c:+.5f} v0^{i}" for i, c in enumerate(e.a_max_coeffs)))
    print(f"gamma {e.gamma:.3f} rad/m (R^2 {fit.gamma_r2:.3f})")
    print(f"{'v_x0 m/s':>9} {'boundary inside':>16} {'area covered':>13}")
    for p in fit.per_speed:
        print(f"{p.speed:9.0f} {p.boundary_inside:16.1%} {p.area_covered:13.1%}")
    print(f"wrote {out}")
    if args.figures:
        for figure in plot_all(samples, fit, Path(args.figures)):
            print(f"wrote {figure}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """``envelope`` and its sub-command ``identify`` with its options."""
    envelope = sub.add_parser("envelope", help="acceleration envelope of the double integrator")
    envelope_sub = envelope.add_subparsers(dest="envelope_command", required=True)
    identify = envelope_sub.add_parser(
        "identify", help="identify the envelope by random sampling of the plant"
    )
    identify.add_argument(
        "--samples",
        type=int,
        default=20000,
        help="total samples, split over 8 speeds (default 20000)",
    )
    identify.add_argument(
        "--seed", type=int, default=0, help="random seed (the result is deterministic for a seed)"
    )
    identify.add_argument("--mu", type=float, default=1.0, help="road friction to identify at")
    identify.add_argument(
        "--workers", type=int, default=None, help="processes (default: all cores)"
    )
    identify.add_argument("--out", default="out/envelope.json", help="envelope file to write")
    identify.add_argument(
        "--figures", default="out/envelope", help="directory for the figures (empty: none)"
    )
    identify.set_defaults(func=_cmd_envelope_identify)
