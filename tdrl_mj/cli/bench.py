"""`tdrl-mj bench TARGET`: speed measured side by side in one run, printed with ratios.

Speed targets live here, never in timed tests. Each target's module provides a
`print_bench_*(quick=False)` function.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from tdrl_mj.experiments import bench_agent, bench_priors, bench_render
from tdrl_mj.sim import bench as sim_bench
from tdrl_mj.world import bench as world_bench

TARGETS: dict[str, Callable[..., None]] = {
    "world": world_bench.print_bench_world,
    "sim": sim_bench.print_bench_sim,
    "agent": bench_agent.print_bench_agent,
    "priors": bench_priors.print_bench_priors,
    "render": bench_render.print_bench_render,
}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `bench` subcommand."""
    parser = subparsers.add_parser("bench",
                                   help="speed benchmarks (world, sim, agent, priors, render)")
    parser.add_argument("target", choices=sorted(TARGETS))
    parser.add_argument("--quick", action="store_true", help="shorter measurements")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    TARGETS[args.target](quick=args.quick)
    return 0
