"""Snapshot export in the SWIFT HDF5 layout, for swiftsimio (``swiftsimio.load(path)``).

Layout (SWIFT documentation, "Snapshots", doc/RTD/source/Snapshots/index.rst;
what swiftsimio's metadata reader looks up is noted where it matters):

* ``/Header`` attributes, GADGET-2's with SWIFT's additions: ``NumPart_ThisFile``
  (int64[6]), ``NumPart_Total``/``NumPart_Total_HighWord`` (uint32[6], low and
  high 32 bits), ``MassTable``/``InitialMassTable`` (float64[6], all 0: masses are
  in ``Masses``), ``Flag_Entropy_ICs``, ``NumFilesPerSnapshot`` (1), ``ThisFile``
  (0), ``Dimension`` (3), ``Time``, ``Redshift`` (0), ``Scale-factor`` (1),
  ``BoxSize`` (float64[3]), ``OutputType`` (``FullVolume``: swiftsimio picks its
  snapshot reader on it), ``Code``, ``RunName``. Scalars are stored as 1-element
  arrays, as SWIFT writes them and as swiftsimio reads them (``attr[0]``);
* ``/Units`` (the units of the particle arrays) and ``/InternalCodeUnits`` (the
  code's own units: here the converter's N-body units), each with ``Unit mass in
  cgs (U_M)``, ``Unit length in cgs (U_L)``, ``Unit time in cgs (U_t)``, ``Unit
  current in cgs (U_I)``, ``Unit temperature in cgs (U_T)``;
* ``/Cosmology``: ``Cosmological run`` = 0 (SWIFT writes 0 outside cosmological
  runs; swiftsimio then builds no cosmology), ``Scale-factor`` 1, ``Redshift`` 0;
* ``/HydroScheme`` (with smoothing lengths): ``Kernel function`` (SWIFT's kernel name), ``Kernel
  gamma`` (H / h, below), ``Dimension``;
* ``/Parameters``: ``InitialConditions:periodic`` (SWIFT's parameter, as a string);
* ``/Code``: ``Code`` = ``fastbridge`` and its version: the file does not claim to
  come from SWIFT (yt's SWIFT frontend looks for ``Code == "SWIFT"``, so yt reads
  the GADGET export instead, docs/io.md);
* ``/PartTypeN`` (0 gas, 1 dark matter, 4 stars, 5 black holes) datasets
  ``Coordinates``, ``Velocities``, ``Masses``, ``ParticleIDs`` and for gas
  ``InternalEnergies``, ``Densities``, ``SmoothingLengths`` (SWIFT's names;
  swiftsimio exposes them as ``coordinates``, ``internal_energies``, ...), each
  with SWIFT's unit attributes: ``U_M``, ``U_L``, ``U_t``, ``U_I``, ``U_T
  exponent`` (1-element float arrays: swiftsimio multiplies the ``/Units`` to
  these powers to attach a unyt unit), ``a-scale exponent`` and ``h-scale
  exponent`` (0: no a or h factors), the two ``Conversion factor to ... CGS``
  values, ``Expression for physical CGS units`` and ``Description``;
* ``/FastBridge``: this framework's attributes (converter, kernel, metadata JSON).

Units: kpc, 1e10 Msun (astropy's IAU nominal Msun) and Gyr, so that swiftsimio
recognises each exactly: it rounds every ``/Units`` value to 5 significant
figures in the nearest of its base units (g, kg, Mearth, Msun; cm ... kpc ...
Gpc; s, yr, Myr, Gyr), so a time unit of kpc/(km/s) = 0.977792 Gyr would be read
as 0.97779 Gyr (2e-6 off), while 1 Gyr is read as exactly 1 Gyr. Velocities are
therefore in kpc/Gyr (= 0.9778 km/s); swiftsimio converts them with ``.to()``.
Its Msun is 3e-6 heavier than astropy's: it reads the mass unit as 1e10 of its
own Msun, so masses in Msun come out as the numbers we wrote.

Smoothing length: SWIFT's kernels are W(r, h) = C / H^3 f(r / H) with the compact
support H = gamma h, gamma = H/h from Dehnen & Aly (2012, table 1) (SWIFT's
src/kernel_hydro.h, whose constants follow that table: 3D gamma = 1.825742 cubic
spline, 1.936492 Wendland C2, 2.207940 Wendland C4; SWIFT docs, "SPH kernels"),
and ``SmoothingLengths`` holds that h (SWIFT's hydro_io.h: "Smoothing lengths
(FWHM of the kernel) of the particles"). Our kernels have support H = 2h
(codes/hydro/kernels.py), so the file holds h_SWIFT = 2 h / gamma for the kernel
the gas was run with (``kernel=``; gamma = sqrt(10/3), sqrt(15/4), sqrt(39/8),
the exact values behind SWIFT's constants): the same support H in SWIFT's
convention (1.0954 h for the cubic spline). swiftsimio's SPH images take their
own gamma whatever the file says (docs/io.md).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import astropy.units as u
import numpy as np

from ..errors import SnapshotError
from ..hydro.kernels import KERNELS
from ..particles import FIELDS
from ..units import DIMENSIONLESS, LENGTH, TIME, Dim, NBodyUnits
from .atomic import as_path
from .gadget_hdf5 import (
    _check_gas_fields,
    _check_unique_ids,
    _code_version,
    _field_values,
    _FileUnits,
    _metadata_json,
    _scalar,
    _staged_types,
    _write_file,
)

__all__ = ["KERNEL_GAMMA", "SWIFT_DATASETS", "SWIFT_FILE_UNITS", "write_swift_snapshot"]

SWIFT_FILE_UNITS = (1e10 * u.Msun, 1 * u.kpc, 1 * u.Gyr)
"""The file's (mass, length, time) units: ones swiftsimio recognises exactly (module docstring)."""

KERNEL_GAMMA = {"cubic": math.sqrt(10.0 / 3.0), "wendland_c2": math.sqrt(15.0 / 4.0),
                "wendland_c4": math.sqrt(39.0 / 8.0)}
"""H / h of SWIFT's convention in 3D (Dehnen & Aly 2012, table 1; SWIFT's src/kernel_hydro.h rounds
them to 1.825742, 1.936492, 2.207940), for each of our kernels (codes/hydro/kernels.py)."""

# SWIFT's kernel_name strings (src/kernel_hydro.h), written to /HydroScheme "Kernel function".
_KERNEL_NAME = {"cubic": "Cubic spline (M4)", "wendland_c2": "Wendland C2", "wendland_c4": "Wendland C4"}

SWIFT_DATASETS = {"position": "Coordinates", "velocity": "Velocities", "mass": "Masses", "id": "ParticleIDs",
                  "u": "InternalEnergies", "rho": "Densities", "h": "SmoothingLengths", "eps": "Softenings"}
"""Our field -> SWIFT dataset name (SWIFT's hydro_io.h / gravity_io.h); other fields keep their name."""

_TYPES = {0: "gas", 1: "dark matter", 4: "stars", 5: "black holes"}  # SWIFT docs, "Structure of the particle arrays"
_BASE = (("M", "g"), ("L", "cm"), ("t", "s"))  # the exponents of a Dim (mass, length, time), SWIFT's symbols
_UNIT_NAMES = ("Unit mass in cgs (U_M)", "Unit length in cgs (U_L)", "Unit time in cgs (U_t)",
               "Unit current in cgs (U_I)", "Unit temperature in cgs (U_T)")


def _file_units() -> _FileUnits:
    m, length, t = (q.si.value for q in SWIFT_FILE_UNITS)
    return _FileUnits(m, length, t)


def _units_group(mass_si: float, length_si: float, time_si: float) -> dict:
    """``/Units`` attributes: each base unit in cgs, as a 1-element array (swiftsimio reads ``[0]``)."""
    values = (mass_si * 1e3, length_si * 1e2, time_si, 1.0, 1.0)  # kg -> g, m -> cm; ampere, kelvin
    return {name: np.array([v]) for name, v in zip(_UNIT_NAMES, values)}


def _unit_expression(dim: Dim) -> str:
    """SWIFT's ``Expression for physical CGS units``, e.g. ``U_M U_L^-3 [ g cm^-3 ]``."""
    def power(sym, e):
        return sym if e == 1 else f"{sym}^{e}"
    ours = [power(f"U_{s}", e) for (s, _), e in zip(_BASE, dim) if e]
    cgs = [power(c, e) for (_, c), e in zip(_BASE, dim) if e]
    return f"{' '.join(ours)} [ {' '.join(cgs)} ]" if ours else "[ - ]"


def _unit_attrs(dim: Dim, file_units: _FileUnits, description: str) -> dict:
    """SWIFT's per-dataset unit attributes (SWIFT docs, "Unit information for individual fields")."""
    to_cgs = file_units.scale_si(dim) * 1e3 ** dim[0] * 1e2 ** dim[1] if dim != DIMENSIONLESS else 1.0
    exps = {"U_M": dim[0], "U_L": dim[1], "U_t": dim[2], "U_I": 0, "U_T": 0}
    return {**{f"{k} exponent": np.array([float(e)]) for k, e in exps.items()},
            "a-scale exponent": np.array([0.0]), "h-scale exponent": np.array([0.0]),
            "Conversion factor to CGS (not including cosmological corrections)": np.array([to_cgs]),
            "Conversion factor to physical CGS (including cosmological corrections)": np.array([to_cgs]),
            "Expression for physical CGS units": _unit_expression(dim),
            "Description": description,
            # a = 1 always: values are physical and comoving alike (swiftsimio's defaults: comoving,
            # convertible), so they combine with its comoving BoxSize without conversions
            "Value stored as physical": np.array([0], np.int32),
            "Property can be converted to comoving": np.array([1], np.int32)}


def _description(name: str, gamma: float | None) -> str:
    if name == "h":
        return (f"Smoothing lengths h of SWIFT's convention: kernel support H = gamma h, gamma = {gamma:.6f} "
                "(/HydroScheme); our h is H / 2")
    doc = FIELDS[name].doc
    return doc[:1].upper() + doc[1:]


def write_swift_snapshot(path, parts_by_type, time, converter: NBodyUnits | None = None, *, box_size=0.0,
                         metadata: dict | None = None, kernel: str = "cubic") -> Path:
    """Write one SWIFT-layout HDF5 snapshot atomically, for ``swiftsimio.load``; returns the path.

    ``parts_by_type`` maps types (0 gas, 1 dark matter, 4 stars, 5 black holes; or
    the names in :data:`codes.io.PARTICLE_TYPES`) to particle sets; empty sets are
    left out; SWIFT's types 2 and 3 (background dark matter, sinks) are not
    GADGET's disk and bulge, so those are refused. ``time`` and ``box_size`` are
    Quantities or numbers in code units (0: no periodic box). ``converter`` gives
    N-body units their physical size (default: the sets' own, when they share
    one). ``kernel``: the SPH kernel the gas was run with (default ``"cubic"``, the
    SPH code's default), which fixes SWIFT's smoothing length h = 2 h_ours / gamma.
    ``metadata``: JSON-serialisable dict. Everything is validated before the file
    is touched; the previous file under ``path`` survives any failure.
    """
    final = as_path(path, "write_swift_snapshot")
    where = f"write_swift_snapshot({final.name})"
    staged, converter = _staged_types(parts_by_type, converter, where)
    for t in staged:
        if t not in _TYPES:
            raise SnapshotError(f"{where}: particle type {t} has no SWIFT counterpart (SWIFT's PartType2 is "
                                "background dark matter, PartType3 sinks, not GADGET's disk and bulge); give the "
                                f"particles as one of {sorted(_TYPES)} ({', '.join(_TYPES.values())})")
    if not isinstance(kernel, str) or kernel not in KERNEL_GAMMA:
        raise SnapshotError(f"{where}: kernel={kernel!r}; choose the gas's SPH kernel, one of {list(KERNELS)}")
    gamma = KERNEL_GAMMA[kernel]
    if not final.parent.is_dir():
        raise SnapshotError(f"{where}: directory {final.parent} does not exist; create it first")
    file_units = _file_units()
    t_file = _scalar(time, TIME, converter, file_units, "time", where)
    box_file = _scalar(box_size, LENGTH, converter, file_units, "box_size", where)
    meta_json = _metadata_json(metadata, where)
    data = {}
    for t, p in staged.items():
        if not len(p):
            continue
        owner = f"{where}: PartType{t}"
        if t == 0:
            _check_gas_fields(owner, p, SWIFT_DATASETS, "swiftsimio users")
        data[t] = {SWIFT_DATASETS.get(name, name): (arr, _unit_attrs(dim, file_units, _description(name, gamma)))
                   for name, arr, dim in _field_values(t, p, converter, file_units, owner, {"h": 2.0 / gamma},
                                                       code="SWIFT")}
    _check_unique_ids([d["ParticleIDs"][0] for d in data.values()], where, code="SWIFT")

    counts = np.zeros(6, np.int64)
    for t, p in staged.items():
        counts[t] = len(p)
    run_name = metadata.get("scene", "") if isinstance(metadata, dict) else ""
    header = {
        "NumPart_ThisFile": counts, "NumPart_Total": (counts & 0xFFFFFFFF).astype(np.uint32),
        "NumPart_Total_HighWord": (counts >> 32).astype(np.uint32), "MassTable": np.zeros(6),
        "InitialMassTable": np.zeros(6), "Flag_Entropy_ICs": np.zeros(6, np.int32),  # InternalEnergies hold u
        "NumFilesPerSnapshot": np.array([1], np.int32), "ThisFile": np.array([0], np.int32),
        "Dimension": np.array([3], np.int32), "Time": np.array([t_file]), "Redshift": np.array([0.0]),
        "Scale-factor": np.array([1.0]), "BoxSize": np.full(3, box_file), "OutputType": "FullVolume",
        "Code": "fastbridge", "RunName": str(run_name),
    }
    groups = {
        "Header": header,
        "Units": _units_group(file_units.mass_si, file_units.length_si, file_units.time_si),
        "InternalCodeUnits": _units_group(converter.mass_si, converter.length_si, converter.time_si),
        "Cosmology": {"Cosmological run": np.array([0], np.int32), "Scale-factor": np.array([1.0]),
                      "Redshift": np.array([0.0])},
        "Parameters": {"InitialConditions:periodic": "1" if box_file > 0 else "0"},
        "Code": {"Code": "fastbridge", "Version": _code_version()},
        "FastBridge": {
            "layout": "swift", "code_version": _code_version(), "kernel": kernel, "kernel_gamma": gamma,
            "converter_mass_kg": converter.mass_si, "converter_length_m": converter.length_si,
            "converter_time_s": converter.time_si,
            "converter_display": json.dumps([x.to_string() for x in converter.display]),
            "fields": json.dumps({str(t): list(p.fields) for t, p in staged.items() if len(p)}),
            "metadata": meta_json,
        },
    }
    if any(SWIFT_DATASETS["h"] in d for d in data.values()):
        groups["HydroScheme"] = {"Kernel function": _KERNEL_NAME[kernel], "Kernel gamma": np.array([gamma]),
                                 "Dimension": np.array([3], np.int32)}

    return _write_file(final, groups, data)
