"""Command line: ``python -m bridge`` runs the default scene and prints its summary table.

    python -m bridge                      # default scene (cluster in a galaxy), summary table
    python -m bridge run cluster_in_galaxy [--t-end MYR] [--n N] [--galaxy-code rebound|direct]
    python -m bridge bench direct         # direct-summation benchmark table
    python -m bridge bench tree           # tree gravity vs pytreegrav and rebound (--sizes 1e4,1e5)
    python -m bridge bench sph            # SPH density + force step table (--sizes 1e4,1e5)
"""

from __future__ import annotations

import argparse
import sys

import astropy.units as u


def _run_scene(args) -> None:
    from .scenes import cluster_in_galaxy as scene

    rows = scene.run(t_end=args.t_end * u.Myr, n_cluster=args.n, n_galaxy=args.n_galaxy,
                     galaxy_code=args.galaxy_code, outputs=args.outputs)
    print(f"scene cluster_in_galaxy: Plummer cluster (N = {args.n}, DirectGravity) in a live Plummer galaxy "
          f"(N = {args.n_galaxy}, {args.galaxy_code}), Bridge dt = 1 Myr, one-way coupling")
    print(scene.table(rows))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bridge", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command")
    run = sub.add_parser("run", help="run a scene")
    run.add_argument("scene", choices=["cluster_in_galaxy"])
    for p in (run, parser):
        p.add_argument("--t-end", type=float, default=50.0, help="end time in Myr (default 50)")
        p.add_argument("--n", type=int, default=500, help="cluster particles (default 500)")
        p.add_argument("--n-galaxy", type=int, default=1000, help="galaxy particles (default 1000)")
        p.add_argument("--galaxy-code", choices=["rebound", "direct"], default="rebound")
        p.add_argument("--outputs", type=int, default=5, help="rows in the table (default 5)")
    bench = sub.add_parser("bench", help="run a benchmark")
    bench.add_argument("name", choices=["direct", "sph", "tree"])
    bench.add_argument("--sizes", type=lambda s: [int(float(v)) for v in s.split(",")], default=None,
                       help="comma-separated particle numbers, e.g. 1e4,1e5 (default: the bench's own)")
    args = parser.parse_args(argv)
    if args.command == "bench":
        from .bench import BENCHES

        if args.sizes is not None and any(n <= 0 for n in args.sizes):
            parser.error("--sizes must be positive")
        kwargs = {}
        if args.sizes is not None:  # the SPH bench runs lattices of side**3 particles
            kwargs = ({"sides": tuple(round(n ** (1 / 3)) for n in args.sizes)} if args.name == "sph"
                      else {"sizes": tuple(args.sizes)})
        print(BENCHES[args.name](**kwargs))
        return 0
    for field in ("t_end", "n", "n_galaxy", "outputs"):
        if getattr(args, field) <= 0:
            parser.error(f"--{field.replace('_', '-')} must be > 0")
    _run_scene(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
