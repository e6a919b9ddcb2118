"""The ``nearlimit`` command line."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from dataclasses import asdict
from pathlib import Path

logger = logging.getLogger("nearlimit")


def _cmd_bench(args: argparse.Namespace) -> int:
    from experiments.bench import bench_plant

    plant = bench_plant(sim_seconds=args.sim_seconds, repeats=args.repeats)
    print("plant (9-DoF, RK4 at 1 ms, stepped every 10 ms)")
    print(f"  real-time factor   {plant.real_time_factor:8.1f} x   (compiled)")
    print(f"  real-time factor   {plant.real_time_factor_vm:8.1f} x   (CasADi VM, same run)")
    print(f"  per 1 ms step      {plant.step_us:8.2f} us")
    report = {"plant": asdict(plant), "planners": {}}
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))
        print(f"wrote {args.json}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="nearlimit", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)

    bench = sub.add_parser("bench", help="benchmark the plant and the planners")
    bench.add_argument("--json", metavar="FILE", help="write the benchmark report as JSON")
    bench.add_argument("--sim-seconds", type=float, default=60.0, help="simulated lap length, s")
    bench.add_argument("--repeats", type=int, default=5, help="repeats (the median is reported)")
    bench.set_defaults(func=_cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
