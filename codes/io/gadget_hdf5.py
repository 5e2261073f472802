"""Snapshots in the GADGET-4 / AREPO HDF5 layout, readable by pynbody, yt and h5py scripts.

Layout (GADGET-4 user guide, section "Snapshot file format", HDF5 variant;
AREPO writes the same groups):

* ``/Header`` attributes: particle counts ``NumPart_ThisFile`` (int32[6]),
  ``NumPart_Total`` and ``NumPart_Total_HighWord`` (uint32[6], the low and
  high 32 bits of the count), ``MassTable`` (float64[6], all 0: every particle
  has its mass in ``Masses``), ``Time``, ``Redshift``, ``BoxSize``,
  ``NumFilesPerSnapshot``, the cosmology (``Omega0``, ``OmegaLambda``,
  ``HubbleParam``) and the ``Flag_*`` switches, with the HDF5 types GADGET-2's
  ``write_header_attributes_in_hdf5`` (io.c) gives them; the unit
  attributes are here too, where AREPO and older readers look;
* ``/Parameters`` attributes: GADGET-4 keeps the run's parameters here, units
  (``UnitLength_in_cm``, ``UnitMass_in_g``, ``UnitVelocity_in_cm_per_s``) and
  cosmology included; pynbody reads units and cosmology from this group when
  it exists, yt merges it over ``/Header``;
* ``/PartTypeN`` (N = 0 gas, 1 dark matter, 4 stars, ...) datasets
  ``Coordinates``, ``Velocities``, ``Masses``, ``ParticleIDs`` and for gas
  ``InternalEnergy``, ``Density``, ``SmoothingLength``, each with GADGET-4's
  scaling attributes (``a_scaling``, ``h_scaling``, ``length_scaling``,
  ``mass_scaling``, ``velocity_scaling``, ``to_cgs``: physical cgs value =
  stored value x a^a_scaling x h^h_scaling x to_cgs);
* ``/FastBridge``: this framework's own attributes (layout version, code
  version, converter, metadata as JSON); GADGET readers ignore a group that
  is not ``PartTypeN``.

The run is non-cosmological: ``ComovingIntegrationOn = 0``, ``Omega0 =
OmegaLambda = 0`` (yt turns cosmology off on ``OmegaLambda == 0``),
``HubbleParam = 1``, ``Redshift = 0`` and every ``a_scaling``/``h_scaling``
is 0, so no reader applies a or h factors; ``Time`` is the physical time in
the file's time unit (length unit / velocity unit, as in GADGET), and
``Time_GYR`` (EAGLE's attribute) carries it in Gyr for pynbody, which
otherwise derives the time from the cosmology.

Multi-file snapshots (``comm=`` with more than one rank, under mpiexec): each rank writes its
own particles to ``BASE.RANK.hdf5`` (``snap_000.hdf5`` -> ``snap_000.0.hdf5``, ``snap_000.1.hdf5``,
...), GADGET-4's naming for ``NumFilesPerSnapshot`` > 1: ``NumPart_ThisFile`` counts the file,
``NumPart_Total`` the snapshot (one Allreduce). pynbody (given ``snap_000``) and yt (given
``snap_000.0.hdf5``) read the set as one snapshot, as does :func:`read_snapshot`. Every rank
validates before any file is touched, and no rank renames its file into place until all have
written theirs; each file carries the set's random ``set_token`` so that a set mixed from two
writes (a crash between the ranks' renames) is refused on reading.

File units (``units=``): ``"gadget"`` (default) is GADGET's customary
kpc, 1e10 Msun, km/s, which yt assumes for every GADGET HDF5 file whatever the
attributes say; values round-trip to within an ulp or two (one multiply out,
one back). ``"code"`` stores the converter's N-body units themselves
(G = 1 in that system, a valid GADGET unit system) and round-trips
bit-identically; pynbody and h5py scripts read the attributes, yt then needs
``unit_base`` (docs/io.md).
"""

from __future__ import annotations

import contextlib
import json
import math
import re
import secrets
from dataclasses import dataclass, field
from importlib import metadata as _importlib_metadata
from pathlib import Path

import astropy.units as u
import h5py
import numpy as np

from ..errors import CodeError, SnapshotError
from ..particles import FIELDS, Particles, _ParticleView, check_finite
from ..units import DIMENSIONLESS, LENGTH, TIME, Dim, NBodyUnits, from_code, to_code
from .atomic import as_path, atomic_path

__all__ = ["FILE_UNITS", "LAYOUT_VERSION", "PARTICLE_TYPES", "Snapshot", "read_snapshot", "write_snapshot"]

LAYOUT_VERSION = 2
"""Version of the layout under ``/FastBridge`` and the datasets it promises; bumped on any incompatible change
(2: ``SmoothingLength`` holds the kernel's support radius 2h, as GADGET's does)."""

PARTICLE_TYPES = {"gas": 0, "dm": 1, "dark_matter": 1, "disk": 2, "bulge": 3, "stars": 4, "bh": 5}
"""Friendly names of GADGET's six particle types (``PartType0`` .. ``PartType5``)."""

# Our field -> GADGET-4 dataset name; a declared field not listed keeps its own name as its dataset.
_DATASET = {"position": "Coordinates", "velocity": "Velocities", "mass": "Masses", "id": "ParticleIDs",
            "u": "InternalEnergy", "rho": "Density", "h": "SmoothingLength", "eps": "Softenings"}
_GAS_FIELDS = ("u", "rho", "h")  # what SPH readers (yt's PartType0, pynbody's gas family) expect
# Stored value / our value: GADGET's SmoothingLength is the radius where the kernel reaches zero
# (Springel 2005, eq. 4: W(r, h) = 0 for r > h); our h is half of it (support 2h, codes/hydro/kernels.py).
_STORED = {"h": 2.0}
_GROUP = "FastBridge"

FILE_UNITS = {"gadget": (1e10 * u.Msun, 1 * u.kpc, 1 * u.km / u.s), "code": None}
"""File unit systems: GADGET's (mass, length, velocity), or None for the converter's own N-body units."""


@dataclass(frozen=True)
class _FileUnits:
    """The file's unit system as SI sizes of its mass, length and time units (time = length / velocity)."""

    mass_si: float
    length_si: float
    time_si: float

    def scale_si(self, dim: Dim) -> float:
        # the same operations as NBodyUnits.scale_si, so equal triples give bit-equal factors
        return self.mass_si ** dim[0] * self.length_si ** dim[1] * self.time_si ** dim[2]

    @classmethod
    def choose(cls, units: str, converter: NBodyUnits, where: str) -> _FileUnits:
        if units not in FILE_UNITS:
            raise SnapshotError(f"{where}: units={units!r}; choose one of {sorted(FILE_UNITS)}")
        if FILE_UNITS[units] is None:
            return cls(converter.mass_si, converter.length_si, converter.time_si)
        m, length, v = (q.si.value for q in FILE_UNITS[units])
        return cls(m, length, length / v)


@dataclass
class Snapshot:
    """What :func:`read_snapshot` returns: the particle sets by GADGET type, time, converter, metadata.

    ``time`` is a Quantity in the converter's display unit; ``code_time`` the same
    in N-body units, what a code's ``evolve`` takes (bit-identical for ``units="code"``).
    """

    particles: dict[int, Particles]
    time: u.Quantity
    code_time: float
    converter: NBodyUnits
    metadata: dict = field(default_factory=dict)
    box_size: u.Quantity | None = None
    code_version: str = ""

    def __getitem__(self, key) -> Particles:
        """``snap[0]`` or ``snap["gas"]``."""
        t = _type_number(key, "snapshot")
        if t not in self.particles:
            raise SnapshotError(f"snapshot has no particles of type {t} ({key!r}); present: {sorted(self.particles)}")
        return self.particles[t]


def _type_number(key, where: str) -> int:
    if isinstance(key, str):
        if key not in PARTICLE_TYPES:
            raise SnapshotError(f"{where}: unknown particle type {key!r}; use one of {sorted(PARTICLE_TYPES)} "
                                "or a GADGET type number 0-5")
        return PARTICLE_TYPES[key]
    if isinstance(key, (int, np.integer)) and not isinstance(key, bool) and 0 <= key <= 5:
        return int(key)
    raise SnapshotError(f"{where}: particle type {key!r} is neither a GADGET type number 0-5 "
                        f"nor one of {sorted(PARTICLE_TYPES)}")


def _code_version() -> str:
    try:
        return _importlib_metadata.version("fastbridge")
    except _importlib_metadata.PackageNotFoundError:
        return "unknown (not installed)"


def _scaling_attrs(dim: Dim, file_units: _FileUnits) -> dict:
    """GADGET-4's per-dataset scaling attributes for a field of dimension ``dim`` (mass, length, time).

    GADGET's base units are length, mass and velocity: time = length / velocity, so
    mass^m length^l time^t = mass^m length^(l+t) velocity^(-t)."""
    m, length, t = dim
    to_cgs = file_units.scale_si(dim) * 1e3 ** m * 1e2 ** length  # kg -> g, m -> cm
    return {"a_scaling": 0.0, "h_scaling": 0.0, "length_scaling": float(length + t), "mass_scaling": float(m),
            "velocity_scaling": float(-t), "to_cgs": to_cgs if dim != DIMENSIONLESS else 1.0}


def _unit_attrs(file_units: _FileUnits) -> dict:
    return {"UnitLength_in_cm": file_units.length_si * 1e2, "UnitMass_in_g": file_units.mass_si * 1e3,
            "UnitVelocity_in_cm_per_s": file_units.length_si / file_units.time_si * 1e2,
            "UnitTime_in_s": file_units.time_si}


# --------------------------------------------------------------------------- writing


def _staged_types(parts_by_type, converter, where: str, allow_empty: bool = False):
    """Validate the sets; return ({type: set}, converter) without touching any file (``allow_empty``: one rank's
    file of a multi-file set, which may hold nothing)."""
    if not hasattr(parts_by_type, "items"):
        raise SnapshotError(f"{where}: parts_by_type must map GADGET types (0 gas, 1 dm, 4 stars, or "
                            f"{sorted(PARTICLE_TYPES)}) to particle sets, got {type(parts_by_type).__name__}")
    staged = {}
    for key, p in parts_by_type.items():
        t = _type_number(key, where)
        if t in staged:
            raise SnapshotError(f"{where}: particle type {t} is given twice ({key!r}); give each type once")
        if not isinstance(p, _ParticleView):
            raise SnapshotError(f"{where}: type {key!r} must be a codes.Particles set, got {type(p).__name__}")
        staged[t] = p
    if not allow_empty and not any(len(p) for p in staged.values()):
        raise SnapshotError(f"{where}: no particles to write; give at least one non-empty set")
    if converter is None:
        convs = {p.converter for p in staged.values() if p.converter is not None}
        if len(convs) != 1:
            raise SnapshotError(
                f"{where}: {'the sets have different converters' if convs else 'no unit converter'}; the file "
                "needs physical units: pass converter=nbody_units(...) (N-body-unit sets are then taken in its units)")
        converter = convs.pop()
    elif not isinstance(converter, NBodyUnits):
        raise SnapshotError(f"{where}: converter must come from codes.units.nbody_units(...), "
                            f"got {type(converter).__name__}")
    return dict(sorted(staged.items())), converter


def _check_gas_fields(owner: str, p, datasets: dict, readers: str) -> None:
    """Gas must carry u, rho and h (SPH readers expect them); ``datasets`` names each one's dataset."""
    for f in _GAS_FIELDS:
        if f not in p.fields:
            raise SnapshotError(f"{owner} (gas) has no field {f!r} ({datasets[f]}), which {readers} "
                                f"expect for gas; add it with add_field({f!r}) and fill it (SPH codes do)")


def _field_values(t: int, p, converter: NBodyUnits, file_units: _FileUnits, owner: str, stored: dict,
                  code: str = "GADGET") -> list:
    """[(field, array, dimension)] of one particle set in file units, validated, without touching any file.

    Float fields are converted to ``file_units`` and multiplied by ``stored[field]`` (stored value / our
    value, default 1) in one multiply; ``id`` comes as uint64 (``code``'s ParticleIDs are unsigned);
    other integer fields pass through with dimension DIMENSIONLESS; ``type`` is checked, not returned."""
    if len(p) > np.iinfo(np.int32).max:
        raise SnapshotError(f"{owner}: {len(p)} particles exceed NumPart_ThisFile's int32; split the set")
    out = []
    for name in p.fields:
        spec = FIELDS[name]
        arr = p.raw(name)
        if name == "type":  # implied by the group; a set that says otherwise is in the wrong group
            if (arr != t).any():
                raise SnapshotError(f"{owner}: the set's 'type' field holds {sorted(set(np.unique(arr)) - {t})}, "
                                    f"not {t}; give each type its own set")
            continue
        if name == "id":
            if len(arr) and arr.min() < 0:
                raise SnapshotError(f"{owner}: particle {int(np.argmin(arr))} has a negative id; {code} "
                                    "ParticleIDs are unsigned: give ids >= 0")
            out.append((name, arr.astype(np.uint64), DIMENSIONLESS))
            continue
        if spec.dtype is np.int64:
            out.append((name, arr, DIMENSIONLESS))
            continue
        check_finite(owner, **{name: arr})
        src = p.converter if p.converter is not None else converter
        factor = src.scale_si(spec.dim) / file_units.scale_si(spec.dim) if spec.dim != DIMENSIONLESS else 1.0
        out.append((name, arr * (factor * stored.get(name, 1.0)), spec.dim))
    return out


def _datasets_of(t: int, p, converter: NBodyUnits, file_units: _FileUnits, where: str) -> dict:
    """{dataset name: (array in file units, attrs)} of one particle type, validated."""
    owner = f"{where}: PartType{t}"
    if t == 0:
        _check_gas_fields(owner, p, _DATASET, "GADGET readers")
    return {_DATASET.get(name, name): (arr, _scaling_attrs(dim, file_units))
            for name, arr, dim in _field_values(t, p, converter, file_units, owner, _STORED)}


def _check_unique_ids(ids: list, where: str, code: str = "GADGET") -> None:
    """ids (one array per type) must be unique across all types, as ``code``'s ParticleIDs are."""
    if not ids:
        return
    ids = np.concatenate(ids)
    if len(np.unique(ids)) != len(ids):
        raise SnapshotError(f"{where}: particle ids repeat across types; {code} ParticleIDs are unique: "
                            "copy() one of the sets to give it fresh ids")


def _metadata_json(metadata, where: str) -> str:
    """``metadata`` (a dict or None) as sorted JSON, or a SnapshotError naming the problem."""
    if metadata is not None and not isinstance(metadata, dict):
        raise SnapshotError(f"{where}: metadata must be a dict, got {type(metadata).__name__}")
    try:
        return json.dumps({} if metadata is None else metadata, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise SnapshotError(f"{where}: metadata must be a JSON-serialisable dict of finite values ({exc}); "
                            "convert Quantities with .to_value(unit) first") from None


def _scalar(value, dim: Dim, converter: NBodyUnits, file_units: _FileUnits, name: str, where: str) -> float:
    """One finite value >= 0 (a Quantity, or a number in code units) in file units."""
    try:
        code = to_code(value, dim, converter, f"{where}: {name}")
    except CodeError as exc:
        raise SnapshotError(str(exc)) from None
    if code.shape != () or not np.isfinite(code) or code < 0:
        raise SnapshotError(f"{where}: {name} must be one finite value >= 0, got {value!r}")
    return float(code) * (converter.scale_si(dim) / file_units.scale_si(dim))


def write_snapshot(path, parts_by_type, time, converter: NBodyUnits | None = None, *, units: str = "gadget",
                   box_size=0.0, metadata: dict | None = None, comm=None) -> Path:
    """Write one GADGET-4/AREPO-layout HDF5 snapshot atomically; returns the path.

    ``parts_by_type`` maps GADGET types (0 gas, 1 dark matter, 4 stars; or the
    names in :data:`PARTICLE_TYPES`) to particle sets; empty sets are left out.
    ``time`` and ``box_size`` are Quantities or numbers in code units (0: no
    periodic box). ``converter`` gives N-body units their physical size (default:
    the sets' own, when they share one). ``metadata``: JSON-serialisable dict,
    by convention with ``scene``, ``integrator`` and ``parameters``. Everything
    is validated before the file is touched; the previous file under ``path``
    survives any failure. ``comm`` (a :class:`codes.parallel.Comm` with more than one rank):
    each rank passes its own particles and writes its file of a multi-file set (module
    docstring); returns this rank's file.
    """
    final = as_path(path, "write_snapshot")
    where = f"write_snapshot({final.name})"
    return _write_part(final, parts_by_type, time, converter, units, box_size, metadata,
                       comm if comm is not None and comm.size > 1 else None, where)


def _part_path(final: Path, rank: int) -> Path:
    """File ``rank`` of the multi-file set named ``final`` (``snap.hdf5`` -> ``snap.RANK.hdf5``, GADGET-4's naming)."""
    stem = final.name[:-len(".hdf5")] if final.name.endswith(".hdf5") else final.name
    return final.with_name(f"{stem}.{rank}.hdf5")


def _agreed(comm, where: str, fn):
    """Run ``fn`` on every rank; if it raised anywhere, raise everywhere (the rank's own error where it has one)."""
    error = None
    try:
        out = fn()
    except Exception as exc:  # noqa: BLE001 - re-raised below, on every rank
        error = exc
    failed = comm.allreduce("io", np.array([0 if error is None else comm.rank + 1], np.int64), "max")[0]
    if error is not None:
        raise error
    if failed:
        raise SnapshotError(f"{where}: rank {failed - 1} failed (its own error says why); no file was changed")
    return out


def _validated(final: Path, parts_by_type, time, converter, units, box_size, metadata, where: str, part: bool):
    """Everything a file needs, checked; raises before anything is written."""
    staged, converter = _staged_types(parts_by_type, converter, where, allow_empty=part)
    file_units = _FileUnits.choose(units, converter, where)
    if not final.parent.is_dir():
        raise SnapshotError(f"{where}: directory {final.parent} does not exist; create it first")
    t_file = _scalar(time, TIME, converter, file_units, "time", where)
    box_file = _scalar(box_size, LENGTH, converter, file_units, "box_size", where)
    meta_json = _metadata_json(metadata, where)
    data = {t: _datasets_of(t, p, converter, file_units, where) for t, p in staged.items() if len(p)}
    _check_unique_ids([d["ParticleIDs"][0] for d in data.values()], where)
    return staged, converter, file_units, t_file, box_file, meta_json, data


def _write_part(final: Path, parts_by_type, time, converter, units, box_size, metadata, comm, where: str) -> Path:
    """Validate, then write one file: the whole snapshot (``comm`` None) or this rank's file of a set (every rank
    validates before any collective, so one rank's bad input raises on all of them with nothing written)."""
    def check():
        return _validated(final, parts_by_type, time, converter, units, box_size, metadata, where, comm is not None)

    staged, converter, file_units, t_file, box_file, meta_json, data = (check() if comm is None
                                                                         else _agreed(comm, where, check))
    counts = np.zeros(6, np.int64)
    for t, p in staged.items():
        counts[t] = len(p)
    n_files, total, token = 1, counts, ""
    if comm is not None:
        n_files, final = comm.size, _part_path(final, comm.rank)
        total = comm.allreduce("io", counts, "sum")
        if not total.any():  # the same on every rank, so every rank raises
            raise SnapshotError(f"{where}: no particles to write on any rank; give at least one non-empty set")
        token = f"{int(comm.allreduce('io', np.array([secrets.randbits(62) if comm.rank == 0 else 0]), 'sum')[0]):x}"
    cosmology = {"Omega0": 0.0, "OmegaLambda": 0.0, "OmegaBaryon": 0.0, "HubbleParam": 1.0}
    header = {
        "NumPart_ThisFile": counts.astype(np.int32), "NumPart_Total": (total & 0xFFFFFFFF).astype(np.uint32),
        "NumPart_Total_HighWord": (total >> 32).astype(np.uint32), "MassTable": np.zeros(6),
        "Time": t_file, "Redshift": 0.0, "BoxSize": box_file, "NumFilesPerSnapshot": np.int32(n_files),
        "Flag_Sfr": np.int32(0), "Flag_Cooling": np.int32(0), "Flag_StellarAge": np.int32(0),
        "Flag_Metals": np.int32(0), "Flag_Feedback": np.int32(0), "Flag_DoublePrecision": np.int32(1),
        "Flag_Entropy_ICs": np.int32(0),  # InternalEnergy holds u, not entropy
        "Time_GYR": t_file * file_units.time_si / u.Gyr.si.scale,
        **cosmology, **_unit_attrs(file_units),
    }
    parameters = {"ComovingIntegrationOn": np.int32(0), "BoxSize": box_file, "Time_GYR": header["Time_GYR"], **cosmology, **_unit_attrs(file_units)}
    ours = {
        "layout_version": np.int32(LAYOUT_VERSION), "code": "fastbridge", "code_version": _code_version(),
        "file_units": units, "file_mass_kg": file_units.mass_si, "file_length_m": file_units.length_si,
        "file_time_s": file_units.time_si, "converter_mass_kg": converter.mass_si,
        "converter_length_m": converter.length_si, "converter_time_s": converter.time_si,
        "converter_display": json.dumps([x.to_string() for x in converter.display]),
        "fields": json.dumps({str(t): list(p.fields) for t, p in staged.items() if len(p)}),
        "metadata": meta_json, "set_token": token,
    }

    return _write_file(final, {"Header": header, "Parameters": parameters, _GROUP: ours}, data, comm, where)


def _write_file(final: Path, groups: dict, data: dict, comm=None, where: str = "") -> Path:
    """Attribute-only ``groups`` and the ``PartType{t}`` datasets of ``data``, written atomically; with ``comm``,
    renamed into place only once every rank has written its file, and returned only once every rank has
    renamed its file (so any rank may read the whole set at once)."""
    def write(tmp: Path) -> None:
        with h5py.File(tmp, "w") as f:
            for group, attrs in groups.items():
                g = f.create_group(group)
                for k, v in attrs.items():
                    g.attrs[k] = v
            for t, datasets in data.items():
                g = f.create_group(f"PartType{t}")
                for name, (arr, attrs) in datasets.items():
                    ds = g.create_dataset(name, data=arr)
                    ds.attrs.update(attrs)

    if comm is None:
        with atomic_path(final) as tmp:
            write(tmp)
        return final

    def write_then_rename():
        with contextlib.ExitStack() as stack:  # a failure on any rank leaves every rank's old file in place
            _agreed(comm, where, lambda: write(stack.enter_context(atomic_path(final))))

    _agreed(comm, where, write_then_rename)  # returns once every rank's file is in place (or raises on all)
    return final


# --------------------------------------------------------------------------- reading


def _attr(group, name: str, where: str):
    try:
        return group.attrs[name]
    except KeyError:
        raise SnapshotError(f"{where}: {group.name} has no attribute {name!r}; the file is incomplete: "
                            "write it again with codes.io.write_snapshot") from None


def read_snapshot(path, comm=None) -> Snapshot:
    """The particle sets, time, converter and metadata of a snapshot written by :func:`write_snapshot`.

    Values come back in the code units of the stored converter (bit-identical for
    ``units="code"`` files). A multi-file set is read whole, given its base name
    (``snap_000.hdf5`` or ``snap_000``) or any of its files; with ``comm`` of as many
    ranks as files, each rank reads its own file. Raises :class:`SnapshotError` for a
    file that is not HDF5, is truncated, comes from another layout version or lacks a
    dataset, and for a set whose files do not belong together.
    """
    path = as_path(path, "read_snapshot")
    where = f"read_snapshot({path})"
    first = path if path.is_file() else _part_path(path, 0)
    if not first.is_file():
        raise SnapshotError(f"{where}: no such file (nor {first.name}, the first file of a multi-file set)")
    head = _read_file(first, where)
    n_files = head.n_files
    if n_files == 1:
        if first != path:
            raise SnapshotError(f"{where}: no such file ({first.name} is a single-file snapshot: read it by name)")
        return head.snapshot()
    base = re.fullmatch(r"(.*)\.\d+\.hdf5", first.name)
    if base is None:
        raise SnapshotError(f"{where}: file {first.name} says it is one of {n_files} but is not named BASE.N.hdf5")
    files = [first.with_name(f"{base.group(1)}.{k}.hdf5") for k in range(n_files)]
    if comm is not None and comm.size > 1:
        if comm.size != n_files:
            raise SnapshotError(f"{where}: the set has {n_files} files and this run {comm.size} ranks; read it "
                                f"with {n_files} ranks (each reads its file) or without comm (the whole set)")
        files = files[comm.rank:comm.rank + 1]
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        raise SnapshotError(f"{where}: the set has {n_files} files and {', '.join(missing)} is missing; "
                            "write the snapshot again")
    parts = [head if f == first else _read_file(f, where) for f in files]
    for q in parts:
        if (q.token, q.n_files, q.total.tolist()) != (head.token, n_files, head.total.tolist()):
            raise SnapshotError(f"{where}: {q.name} belongs to another write of this snapshot than {first.name} "
                                "(set_token, NumFilesPerSnapshot or NumPart_Total differ: a write was interrupted); "
                                "write the snapshot again")
    if comm is None or comm.size == 1:
        got = np.sum([q.counts for q in parts], axis=0)
        if not np.array_equal(got, head.total):
            raise SnapshotError(f"{where}: the files hold {got.tolist()} particles, NumPart_Total says "
                                f"{head.total.tolist()}; a file is missing or incomplete: write the snapshot again")
    snap = _File.joined(parts, where)
    if comm is None or comm.size == 1:
        _check_unique_ids([p.raw("id") for p in snap.particles.values() if "id" in p.fields], where)
    return snap


@dataclass
class _File:
    """One file as read: its header facts and its particles' fields by type, in code units."""

    name: str
    n_files: int
    token: str
    counts: np.ndarray
    total: np.ndarray
    values: dict  # {type: {field: array}}
    fields: dict  # {type: [field names]}
    rest: dict  # Snapshot's other arguments

    def snapshot(self) -> Snapshot:
        return _File.joined([self], self.name)

    @staticmethod
    def joined(parts: list, where: str) -> Snapshot:
        """One Snapshot of the files' particles, concatenated type by type in file order."""
        head = parts[0]
        particles = {}
        for t in sorted({t for q in parts for t in q.fields}):
            have = [q for q in parts if t in q.fields]
            names = have[0].fields[t]
            if any(q.fields[t] != names for q in have):
                raise SnapshotError(f"{where}: the files store different fields for PartType{t}; write it again")
            n = int(sum(q.counts[t] for q in have))
            values = {name: np.concatenate([q.values[t][name] for q in have]) for name in names}
            try:
                particles[t] = Particles(n, converter=head.rest["converter"], fields=names, **values)
            except CodeError as exc:
                raise SnapshotError(f"{where}: PartType{t}: {exc}") from None
        return Snapshot(particles, **head.rest)


def _read_file(path: Path, where: str) -> _File:
    try:
        with h5py.File(path, "r") as f:
            return _read_open(f, f"read_snapshot({path})", path.name)
    except OSError as exc:  # h5py's error for a file that is not (or no longer) valid HDF5
        raise SnapshotError(f"{where}: {path.name} is not a readable HDF5 file, truncated or corrupt ({exc}); "
                            "write it again, or restore it from a copy") from None


def _read_open(f: h5py.File, where: str, name: str) -> _File:
    if _GROUP not in f:
        raise SnapshotError(f"{where}: no /{_GROUP} group, so not written by codes.io.write_snapshot; "
                            "read foreign GADGET files with h5py, pynbody or yt")
    ours = f[_GROUP]
    version = int(_attr(ours, "layout_version", where))
    if version != LAYOUT_VERSION:
        raise SnapshotError(f"{where}: layout version {version}, this reader reads version {LAYOUT_VERSION} "
                            f"(fastbridge {_code_version()}); read it with the fastbridge version that wrote it "
                            f"({_attr(ours, 'code_version', where)}) and write it again")
    try:
        display = tuple(u.Unit(s) for s in json.loads(_attr(ours, "converter_display", where)))
        fields = json.loads(_attr(ours, "fields", where))
        metadata = json.loads(_attr(ours, "metadata", where))
    except (ValueError, TypeError) as exc:
        raise SnapshotError(f"{where}: /{_GROUP} attributes are corrupt ({exc}); write the file again") from None
    converter = NBodyUnits(float(_attr(ours, "converter_mass_kg", where)),
                           float(_attr(ours, "converter_length_m", where)),
                           float(_attr(ours, "converter_time_s", where)), display)
    file_units = _FileUnits(float(_attr(ours, "file_mass_kg", where)), float(_attr(ours, "file_length_m", where)),
                            float(_attr(ours, "file_time_s", where)))
    if "Header" not in f:
        raise SnapshotError(f"{where}: no /Header group; the file is incomplete: write it again")
    header = f["Header"]
    counts = np.asarray(_attr(header, "NumPart_ThisFile", where), dtype=np.int64)

    def to_code_units(arr, dim):
        return arr if dim == DIMENSIONLESS else arr * (file_units.scale_si(dim) / converter.scale_si(dim))

    total = (np.asarray(_attr(header, "NumPart_Total", where), dtype=np.int64)
             + (np.asarray(_attr(header, "NumPart_Total_HighWord", where), dtype=np.int64) << 32))
    by_type, names_by_type = {}, {}
    for key, names in fields.items():
        t = int(key)
        gname = f"PartType{t}"
        if gname not in f:
            raise SnapshotError(f"{where}: /{gname} is missing though /{_GROUP} lists it; write the file again")
        g, n = f[gname], int(counts[t])
        values = {}
        for name in names:
            if name not in FIELDS:
                raise SnapshotError(f"{where}: field {name!r} of {gname} is not declared in this session; "
                                    "import the module that declares it (codes.particles.declare_field) first")
            spec = FIELDS[name]
            if name == "type":
                values[name] = np.full(n, t, dtype=np.int64)
                continue
            dname = _DATASET.get(name, name)
            if dname not in g:
                raise SnapshotError(f"{where}: /{gname}/{dname} ({name}) is missing; write the file again")
            arr = g[dname][...]
            shape = (n,) if spec.width == 1 else (n, spec.width)
            if arr.shape != shape:
                raise SnapshotError(f"{where}: /{gname}/{dname} has shape {arr.shape}, NumPart_ThisFile "
                                    f"says {shape}; the file is inconsistent: write it again")
            values[name] = (arr.astype(np.int64) if spec.dtype is np.int64
                            else to_code_units(arr, spec.dim) / _STORED.get(name, 1.0))
        by_type[t], names_by_type[t] = values, names
    time_code = to_code_units(float(_attr(header, "Time", where)), TIME)
    box = float(_attr(header, "BoxSize", where))
    box_size = from_code(to_code_units(box, LENGTH), LENGTH, converter) if box > 0 else None
    if not math.isfinite(time_code):
        raise SnapshotError(f"{where}: /Header Time is not finite; the file is corrupt: write it again")
    rest = {"time": from_code(time_code, TIME, converter), "code_time": time_code, "converter": converter,
            "metadata": metadata, "box_size": box_size, "code_version": str(_attr(ours, "code_version", where))}
    return _File(name, int(_attr(header, "NumFilesPerSnapshot", where)), str(ours.attrs.get("set_token", "")),
                 counts, total, by_type, names_by_type, rest)
