"""Command line: ``python -m bridge`` runs the default scene and prints its tables.

    python -m bridge                      # default: 47 Myr of the galaxy scene (n = 6000 gas), FAST and Ind side by side
    python -m bridge run evrard|explosion|galaxy [--integrator fast|ind|both] [--n N] [--t-end T] [--outputs K]
                                          [--json FILE] [--snapshots DIR] [--set NAME=VALUE ...]
                                          [--checkpoint FILE] [--checkpoint-every 10m|sim:0.5] [--restart FILE]
    python -m bridge run cluster_in_galaxy [--t-end MYR] [--n N] [--n-galaxy N] [--galaxy-code rebound|direct]
    python -m bridge run sod               # SPH alone against the exact Riemann solution, three resolutions
    python -m bridge run sedov [--n N]     # SPH alone against the Sedov-Taylor similarity solution
    python -m bridge run plummer [--n N] [--t-end T]   # the tree code's block steps alone
    python -m bridge report evrard|explosion|galaxy [--n N] [--t-end T] [--out DIR]   # error against run time
    python -m bridge bench direct         # direct-summation benchmark table
    python -m bridge bench tree           # tree gravity vs pytreegrav and rebound (--sizes 1e4,1e5 --thetas 0.7)
    python -m bridge bench sph            # SPH density + force step table (--sizes 1e4,1e5)

Times of the Evrard scenes are in N-body units (G = M = R = 1), of the
galaxy scene in its code units (4.71 Myr; n = gas particles), of the cluster scene in Myr.

Checkpoints of the FAST scenes (docs/checkpoints.md): ``--checkpoint-every``
takes a wall-clock interval (``30s``, ``10m``, ``1h``) or a model-time interval
(``sim:0.5``); checkpoints go to ``--checkpoint`` (default
``checkpoint_SCENE_INTEGRATOR.h5`` here), are written at synchronised times
only and once more at the end. ``--restart FILE`` continues a run to its
t_end (or a later ``--t-end``) bit for bit. SIGTERM/SIGINT write a checkpoint
at the next synchronised time and exit with code 75; a failed step exits
with code 70 naming the last good checkpoint.
"""

from __future__ import annotations

import argparse
import math
import json
import os
import sys
from pathlib import Path

import astropy.units as u

from codes.errors import ParameterError, SnapshotError

from .runner import EXIT_FAILED, EXIT_INTERRUPTED, Checkpointing, Interrupted, RunFailed, parse_every, \
    restart_arguments

FAST_SCENES = ("evrard", "explosion", "galaxy")
# the options of `run` (the first ten are the FAST scenes'), and those each other scene uses
_SCENE_OPTIONS = ("t_end", "n", "outputs", "integrator", "json", "snapshots", "set", "checkpoint",
                  "checkpoint_every", "restart", "n_galaxy", "galaxy_code")
_SCENE_OPTIONS_OF = {"cluster_in_galaxy": ("n", "t_end", "outputs", "n_galaxy", "galaxy_code"),
                     "sod": ("t_end",), "sedov": ("n",), "plummer": ("n", "t_end", "outputs")}
DEFAULT = {"scene": "galaxy", "n": 6000, "t_end": 10.0, "outputs": 5, "integrator": "both"}


def _flag(option: str) -> str:
    return "--" + option.replace("_", "-")


def _run_cluster(args) -> None:
    from .scenes import cluster_in_galaxy as scene

    n = 500 if args.n is None else args.n
    t_end = 50.0 if args.t_end is None else args.t_end
    n_galaxy = 1000 if args.n_galaxy is None else args.n_galaxy
    galaxy_code = args.galaxy_code or "rebound"
    rows = scene.run(t_end=t_end * u.Myr, n_cluster=n, n_galaxy=n_galaxy,
                     galaxy_code=galaxy_code, outputs=5 if args.outputs is None else args.outputs)
    print(f"scene cluster_in_galaxy: Plummer cluster (N = {n}, DirectGravity) in a live Plummer galaxy "
          f"(N = {n_galaxy}, {galaxy_code}), Bridge dt = 1 Myr, one-way coupling")
    print(scene.table(rows))


def _progress(scene: str, integrator: str, row: dict) -> None:
    """One line per output on a terminal (stderr); silent otherwise."""
    if sys.stderr.isatty():
        print(f"{scene} {integrator}: t = {row['t']:.4g}  dE/E = {row['dE/E']:+.2e}  wall {row['wall']:.1f} s",
              file=sys.stderr, flush=True)


def _log(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _settings(pairs, scene: str, parser) -> dict:
    """``--set name=value`` pairs as keywords of the scene's build (numbers where they parse)."""
    import inspect

    from .scenes import SCENES

    params = inspect.signature(SCENES[scene].build).parameters
    allowed = set(params) - {"name", "n", "integrator"}
    out = {}
    for pair in pairs or ():
        name, sep, value = pair.partition("=")
        if not sep or not name.isidentifier():
            parser.error(f"--set wants name=value (e.g. eps=0.05), got {pair!r}")
        if name not in allowed:
            parser.error(f"--set {name}: {scene} has no such build parameter; choose from {sorted(allowed)}")
        try:
            out[name] = int(value) if value.lstrip("-").isdigit() else float(value)
        except ValueError:
            parser.error(f"--set {name}: {value!r} is not a number")
        default = params[name].default
        if isinstance(default, u.Quantity):  # a number in the unit of the default (e.g. sn_rate in 1 / Myr)
            out[name] = str(out[name] * default.unit)
    return out


def _run_fast(scene_name, n, t_end, outputs, integrator, json_file, checkpoints=None, settings=None,
              snapshots=None) -> None:
    """Run FAST and/or Ind; ``checkpoints(integrator)`` gives each run's Checkpointing (None: none)."""
    from .scenes import FAST_RUNNERS
    from .scenes.tables import tables

    which = ("fast", "ind") if integrator == "both" else (integrator,)
    results = [FAST_RUNNERS[scene_name](n=n, t_end=t_end, outputs=outputs, integrator=i, progress=_progress,
                                        checkpoint=None if checkpoints is None else checkpoints(i),
                                        snapshots=None if snapshots is None else os.path.join(snapshots, i),
                                        **(settings or {}))
               for i in which]
    print(tables(results))
    if json_file:
        with open(json_file, "w") as f:
            json.dump(results, f, indent=1)


def _restart_fast(args, parser) -> None:
    """``run SCENE --restart FILE``: the run stored in FILE, to its t_end or to --t-end."""
    from .scenes import SCENES
    from .scenes.tables import tables

    try:
        name, stored = restart_arguments(args.restart)
    except SnapshotError as exc:
        parser.error(str(exc))
    if name != args.scene:
        parser.error(f"{args.restart} is a checkpoint of scene {name!r}; run `python -m bridge run {name} "
                     f"--restart {args.restart}`")
    for opt, key in (("n", "n"), ("outputs", "outputs"), ("integrator", "integrator")):
        given = getattr(args, opt)
        if given is not None and given != stored[key]:
            parser.error(f"--{opt} {given}: {args.restart} was written with {key} = {stored[key]!r}; "
                         "leave it out (a restart runs the stored set-up; only --t-end may change)")
    if args.t_end is not None:
        stored["t_end"] = args.t_end
    every = None if args.checkpoint_every is None else parse_every(args.checkpoint_every)
    ck = Checkpointing(Path(args.checkpoint or args.restart), every=every, restart=Path(args.restart), log=_log)
    result = SCENES[name].run(**stored, progress=_progress, checkpoint=ck)
    print(tables([result]))
    if args.json:
        with open(args.json, "w") as f:
            json.dump([result], f, indent=1)


def _fast_command(args, parser) -> int:
    """A FAST scene from the command line, with checkpoints; the exit code."""
    if args.integrator == "both" and (args.checkpoint or args.restart):
        parser.error("--checkpoint and --restart take one run: give --integrator fast or ind")
    try:
        if args.restart:
            _restart_fast(args, parser)
            return 0
        every = None if args.checkpoint_every is None else parse_every(args.checkpoint_every)
        wanted = every is not None or args.checkpoint is not None

        def checkpoints(integrator: str) -> Checkpointing:
            path = Path(args.checkpoint or f"checkpoint_{args.scene}_{integrator}.h5")
            return Checkpointing(path, every=every, final=wanted, log=_log if wanted else lambda line: None)

        _run_fast(args.scene, args.n, args.t_end, 5 if args.outputs is None else args.outputs,
                  args.integrator or "fast", args.json, checkpoints, _settings(args.set, args.scene, parser),
                  args.snapshots)
    except (ParameterError, SnapshotError) as exc:
        parser.error(str(exc))
    except Interrupted as exc:
        _log(str(exc))
        return EXIT_INTERRUPTED
    except RunFailed as exc:
        _log(f"error: {exc}")
        return EXIT_FAILED
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bridge", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command")
    run = sub.add_parser("run", help="run a scene")
    run.add_argument("scene", choices=[*FAST_SCENES, "cluster_in_galaxy", "sod", "sedov", "plummer"])
    run.add_argument("--t-end", type=float, default=None, help="end time (the scene's default)")
    run.add_argument("--n", type=int, default=None, help="particles (the scene's default)")
    run.add_argument("--outputs", type=int, default=None, help="rows in the energy table (default 5)")
    run.add_argument("--integrator", choices=["fast", "ind", "both"], default=None,
                     help="FAST scenes: the integrator (default fast; both: FAST and Ind side by side)")
    run.add_argument("--json", default=None, help="FAST scenes: write tables, history and parameters here")
    run.add_argument("--snapshots", default=None, metavar="DIR",
                     help="FAST scenes: GADGET-4-layout HDF5 snapshots at t = 0 and every output, in DIR/INTEGRATOR/")
    run.add_argument("--set", action="append", metavar="NAME=VALUE",
                     help="FAST scenes: a build parameter of the scene (eps, theta, cfl, step_factor, dt_max, ...; "
                          "code units, or the unit of a default that has one, e.g. sn_rate in 1/Myr)")
    run.add_argument("--checkpoint", default=None, metavar="FILE",
                     help="FAST scenes: checkpoint file (default checkpoint_SCENE_INTEGRATOR.h5 here)")
    run.add_argument("--checkpoint-every", default=None, metavar="X",
                     help="FAST scenes: checkpoint every wall-clock interval (30s, 10m, 1h) or model time (sim:0.5)")
    run.add_argument("--restart", default=None, metavar="FILE",
                     help="FAST scenes: continue the run stored in this checkpoint (to its t_end, or --t-end)")
    run.add_argument("--n-galaxy", type=int, default=None, help="cluster_in_galaxy: galaxy particles (default 1000)")
    run.add_argument("--galaxy-code", choices=["rebound", "direct"], default=None,
                     help="cluster_in_galaxy: the galaxy's gravity code (default rebound)")
    rep = sub.add_parser("report", help="work-precision sweep of a FAST scene (FAST and Ind)")
    rep.add_argument("scene", choices=list(FAST_SCENES))
    rep.add_argument("--n", type=int, default=2000, help="particles (default 2000)")
    rep.add_argument("--t-end", type=float, default=1.0, help="end time (default 1)")
    rep.add_argument("--out", default="docs/results", help="directory for the table and plot (default docs/results)")
    bench = sub.add_parser("bench", help="run a benchmark")
    bench.add_argument("name", choices=["direct", "sph", "tree"])
    bench.add_argument("--sizes", type=lambda s: [int(float(v)) for v in s.split(",")], default=None,
                       help="comma-separated particle numbers, e.g. 1e4,1e5 (default: the bench's own)")
    bench.add_argument("--thetas", type=lambda s: [float(v) for v in s.split(",")], default=None,
                       help="tree bench: comma-separated opening angles (default 0.5,0.7)")
    args = parser.parse_args(argv)
    if args.command == "bench":
        from .bench import BENCHES

        if args.sizes is not None and any(n <= 0 for n in args.sizes):
            parser.error("--sizes must be positive")
        kwargs = {}
        if args.sizes is not None:  # the SPH bench runs lattices of side**3 particles
            kwargs = ({"sides": tuple(round(n ** (1 / 3)) for n in args.sizes)} if args.name == "sph"
                      else {"sizes": tuple(args.sizes)})
        if args.thetas is not None:
            if args.name != "tree" or any(not 0 < t <= 1.5 for t in args.thetas):
                parser.error("--thetas is for the tree bench, each within (0, 1.5]")
            kwargs["thetas"] = tuple(args.thetas)
        print(BENCHES[args.name](**kwargs))
        return 0
    if args.command == "report":
        from .report import sweep, write

        if args.n <= 0 or not (math.isfinite(args.t_end) and args.t_end > 0):
            parser.error("--n and --t-end must be finite and > 0")
        print(write(sweep(args.scene, args.n, args.t_end), args.scene, args.out, args.n, args.t_end))
        return 0
    if args.command is None:
        d = DEFAULT
        print("default scene: 47 Myr of the galaxy scene (live dark-matter halo and stars, a gas disk with "
              "radiative cooling and supernova-like heating), FAST beside Ind (python -m bridge run --help for more)")
        _run_fast(d["scene"], d["n"], d["t_end"], d["outputs"], d["integrator"], None)
        return 0
    for field in ("t_end", "n", "n_galaxy", "outputs"):
        v = getattr(args, field)
        if v is not None and not (math.isfinite(v) and v > 0):
            parser.error(f"--{field.replace('_', '-')} must be finite and > 0")
    takes = _SCENE_OPTIONS_OF.get(args.scene, _SCENE_OPTIONS[:10])  # an option the scene would ignore is refused
    ignored = [k for k in _SCENE_OPTIONS if getattr(args, k) is not None and k not in takes]
    if ignored:
        parser.error(f"scene {args.scene} takes {', '.join(map(_flag, takes))}; "
                     f"{', '.join(map(_flag, ignored))} would be ignored")
    if args.scene == "cluster_in_galaxy":
        _run_cluster(args)
    elif args.scene == "sod":
        from .scenes import sod

        print(sod.table(sod.run(t_end=0.2 if args.t_end is None else args.t_end)))
    elif args.scene == "sedov":
        from .scenes import sedov

        print(sedov.table(sedov.run(n=32 if args.n is None else round(args.n ** (1 / 3)))))
    elif args.scene == "plummer":
        from .scenes import plummer

        kw = {k: v for k, v in (("n", args.n), ("t_end", args.t_end)) if v is not None}
        print(plummer.table(plummer.run(outputs=5 if args.outputs is None else args.outputs, **kw)))
    else:
        return _fast_command(args, parser)
    return 0


if __name__ == "__main__":
    sys.exit(main())
