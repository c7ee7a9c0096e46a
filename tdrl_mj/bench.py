"""`tdrl-mj bench TARGET`: speed measured side by side in one run, printed with ratios.

Speed targets live here, never in timed tests. Each target's module provides a
`print_bench_*(quick=False)` function; this dispatcher only imports the one asked for.
"""

from __future__ import annotations

import argparse
import importlib

TARGETS = {
    "world": ("tdrl_mj.world.bench", "print_bench_world"),
    "sim": ("tdrl_mj.sim.bench", "print_bench_sim"),
    "agent": ("tdrl_mj.experiments.bench_agent", "print_bench_agent"),
    "render": ("tdrl_mj.render.bench", "print_bench_render"),
}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bench", help="speed benchmarks (world, sim, agent, render)")
    parser.add_argument("target", choices=sorted(TARGETS))
    parser.add_argument("--quick", action="store_true", help="shorter measurements")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    module_name, function = TARGETS[args.target]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        from tdrl_mj.cli import CliError

        raise CliError(f"benchmark {args.target!r} is not available in this build ({exc})"
                       ) from None
    getattr(module, function)(quick=args.quick)
    return 0
