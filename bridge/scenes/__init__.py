"""Named scenes: each builds only the codes it needs and reports its error and run time."""

import functools

from . import cluster_in_galaxy, evrard, galaxy, plummer, sedov, sod

SCENES = {"cluster_in_galaxy": cluster_in_galaxy, "evrard": evrard, "explosion": evrard, "galaxy": galaxy,
          "plummer": plummer, "sedov": sedov, "sod": sod}

FAST_RUNNERS = {"evrard": functools.partial(evrard.run, "evrard"),
                "explosion": functools.partial(evrard.run, "explosion"), "galaxy": galaxy.run}
"""The scenes run by FAST (or Ind): run(n, t_end, outputs, integrator, keep_state, progress, **accuracy)."""

__all__ = ["FAST_RUNNERS", "SCENES", "cluster_in_galaxy", "evrard", "galaxy", "plummer", "sedov", "sod"]
