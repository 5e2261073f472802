"""Named scenes: each builds only the codes it needs and reports its error and run time."""

from . import cluster_in_galaxy, evrard, plummer, sedov, sod

SCENES = {"cluster_in_galaxy": cluster_in_galaxy, "evrard": evrard, "explosion": evrard, "plummer": plummer,
          "sedov": sedov, "sod": sod}

__all__ = ["SCENES", "cluster_in_galaxy", "evrard", "plummer", "sedov", "sod"]
