"""GADGET-4/AREPO-layout HDF5 snapshots: round trip, layout, atomic writes, bad input, pynbody and yt."""

import json
import warnings
from importlib import metadata

import astropy.units as u
import h5py
import numpy as np
import pytest
from helpers import tol

from codes import Particles, nbody_units
from codes.errors import CodeError, ParticleError, SnapshotError
from codes.ic import evrard, plummer
from codes.io import LAYOUT_VERSION, read_snapshot, write_snapshot

CONV = nbody_units(mass=1e10 * u.Msun, length=1 * u.kpc)
T_CODE = 0.75  # snapshot time, N-body units of CONV


@pytest.fixture(scope="module")
def sets():
    """Gas (an Evrard sphere, with u, rho, h), dark matter and stars, all in N-body units."""
    gas = evrard(200, sampling="random", seed=3)
    dm = plummer(300, seed=4)
    stars = plummer(50, seed=5)
    stars.position = stars.raw("position") * 0.1
    return {"gas": gas, "dm": dm, "stars": stars}


def write(path, sets, **kw):
    return write_snapshot(path, sets, kw.pop("time", T_CODE), kw.pop("converter", CONV), **kw)


# --------------------------------------------------------------------------- round trip


def test_code_units_round_trip_is_bit_identical(tmp_path, sets):
    snap = read_snapshot(write(tmp_path / "s.hdf5", sets, units="code", metadata={"scene": "test"}))
    for name, p in sets.items():
        q = snap[name]
        assert q.fields == p.fields
        for f in p.fields:  # mass, position, velocity, id, and u, h, rho for gas
            assert q.raw(f).dtype == p.raw(f).dtype
            assert np.array_equal(q.raw(f), p.raw(f)), f"{name}.{f} changed"
    assert snap.code_time == T_CODE
    assert snap.time.to_value(u.s) == pytest.approx(T_CODE * CONV.time_si, rel=tol("units.roundtrip_rel"))
    assert (snap.converter.mass_si, snap.converter.length_si, snap.converter.time_si) == \
        (CONV.mass_si, CONV.length_si, CONV.time_si)
    assert snap.converter.display == CONV.display
    assert snap.metadata == {"scene": "test"}
    assert snap.code_version == metadata.version("fastbridge")


def test_gadget_units_round_trip_is_within_rounding(tmp_path, sets):
    snap = read_snapshot(write(tmp_path / "s.hdf5", sets))
    rel = tol("io.gadget_roundtrip_rel")
    for name, p in sets.items():
        q = snap[name]
        assert np.array_equal(q.raw("id"), p.raw("id"))
        for f in p.fields:
            if f != "id":
                np.testing.assert_allclose(q.raw(f), p.raw(f), rtol=rel, atol=0, err_msg=f"{name}.{f}")
    assert abs(snap.code_time / T_CODE - 1) < rel


def test_sets_with_their_own_converter_and_quantities(tmp_path):
    """A set carrying a converter is converted to the snapshot's; time and box may be Quantities."""
    other = nbody_units(mass=1 * u.Msun, length=1 * u.pc)
    p = Particles(3, converter=other, mass=[1, 2, 3] * u.Msun, position=np.eye(3) * u.pc)
    snap = read_snapshot(write_snapshot(tmp_path / "s.hdf5", {1: p}, 10 * u.Myr, CONV, box_size=2 * u.kpc))
    conv = tol("units.roundtrip_rel")
    np.testing.assert_allclose(snap[1].mass.to_value(u.Msun), [1, 2, 3], rtol=conv)
    np.testing.assert_allclose(snap[1].position.to_value(u.pc), np.eye(3), rtol=conv)
    assert snap.time.to_value(u.Myr) == pytest.approx(10, rel=conv)
    assert snap.box_size.to_value(u.kpc) == pytest.approx(2, rel=conv)
    # without a converter argument the sets' own converter is the snapshot's
    assert read_snapshot(write_snapshot(tmp_path / "t.hdf5", {1: p}, 0.0)).converter == other


# --------------------------------------------------------------------------- layout


HEADER = {  # attribute: (dtype kind, shape); the GADGET-2 HDF5 types
    "NumPart_ThisFile": ("i", (6,)), "NumPart_Total": ("u", (6,)), "NumPart_Total_HighWord": ("u", (6,)),
    "MassTable": ("f", (6,)), "Time": ("f", ()), "Redshift": ("f", ()), "BoxSize": ("f", ()),
    "NumFilesPerSnapshot": ("i", ()), "Omega0": ("f", ()), "OmegaLambda": ("f", ()), "HubbleParam": ("f", ()),
    "Flag_Sfr": ("i", ()), "Flag_Cooling": ("i", ()), "Flag_StellarAge": ("i", ()), "Flag_Metals": ("i", ()),
    "Flag_Feedback": ("i", ()), "Flag_DoublePrecision": ("i", ()),
}
UNITS = ("UnitLength_in_cm", "UnitMass_in_g", "UnitVelocity_in_cm_per_s")


def test_h5py_layout(tmp_path, sets):
    path = write(tmp_path / "s.hdf5", sets, box_size=0.0, metadata={"scene": "evrard", "parameters": {"eps": 0.02}})
    n = {0: len(sets["gas"]), 1: len(sets["dm"]), 4: len(sets["stars"])}
    rel = tol("io.attr_rel")
    with h5py.File(path, "r") as f:
        h = f["Header"].attrs
        for k, (kind, shape) in HEADER.items():
            assert np.asarray(h[k]).dtype.kind == kind and np.shape(h[k]) == shape, k
        assert list(h["NumPart_ThisFile"]) == [n.get(t, 0) for t in range(6)]
        assert list(h["NumPart_Total"]) == list(h["NumPart_ThisFile"]) and not h["NumPart_Total_HighWord"].any()
        assert not h["MassTable"].any() and h["Redshift"] == 0 and h["HubbleParam"] == 1
        assert h["Omega0"] == 0 and h["OmegaLambda"] == 0 and h["NumFilesPerSnapshot"] == 1
        assert h["Flag_DoublePrecision"] == 1
        p = f["Parameters"].attrs
        assert p["ComovingIntegrationOn"] == 0 and p["HubbleParam"] == 1
        # GADGET units: kpc, 1e10 Msun, km/s; time unit kpc / (km/s)
        want = ((1 * u.kpc).cgs.value, (1e10 * u.Msun).cgs.value, 1e5)
        for g in (h, p):
            np.testing.assert_allclose([g[k] for k in UNITS], want, rtol=rel)
        t_unit = (1 * u.kpc / (u.km / u.s)).to_value(u.s)
        assert h["Time"] == pytest.approx(T_CODE * CONV.time_si / t_unit, rel=rel)
        assert p["Time_GYR"] == pytest.approx(T_CODE * CONV.time_si / (1 * u.Gyr).to_value(u.s), rel=rel)
        assert sorted(k for k in f if k.startswith("PartType")) == ["PartType0", "PartType1", "PartType4"]
        for t, count in n.items():
            g = f[f"PartType{t}"]
            for name, shape in (("Coordinates", (count, 3)), ("Velocities", (count, 3)), ("Masses", (count,)),
                                ("ParticleIDs", (count,))):
                assert g[name].shape == shape and g[name].dtype == (np.uint64 if name == "ParticleIDs" else np.float64)
                assert g[name].attrs["a_scaling"] == 0 and g[name].attrs["h_scaling"] == 0
        gas = f["PartType0"]
        for name in ("InternalEnergy", "Density", "SmoothingLength"):
            assert gas[name].shape == (n[0],) and gas[name].dtype == np.float64
        assert gas["Coordinates"].attrs["length_scaling"] == 1
        assert gas["InternalEnergy"].attrs["velocity_scaling"] == 2
        np.testing.assert_allclose(gas["Masses"].attrs["to_cgs"], want[1], rtol=rel)
        np.testing.assert_allclose(gas["Coordinates"][...], sets["gas"].raw("position") * CONV.length_si / (1 * u.kpc).si.value,
                                   rtol=rel)
        ours = f["FastBridge"].attrs
        assert ours["layout_version"] == LAYOUT_VERSION and ours["code"] == "fastbridge"
        assert ours["code_version"] == metadata.version("fastbridge")
        assert json.loads(ours["metadata"]) == {"scene": "evrard", "parameters": {"eps": 0.02}}
        assert ours["converter_length_m"] == CONV.length_si


def test_names_and_type_numbers_are_the_same(tmp_path, sets):
    a = write(tmp_path / "a.hdf5", sets)
    b = write(tmp_path / "b.hdf5", {0: sets["gas"], 1: sets["dm"], 4: sets["stars"]})
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        assert list(fa["Header"].attrs["NumPart_ThisFile"]) == list(fb["Header"].attrs["NumPart_ThisFile"])
        assert np.array_equal(fa["PartType4/Coordinates"][...], fb["PartType4/Coordinates"][...])


# --------------------------------------------------------------------------- atomic write


def test_a_failed_write_leaves_the_previous_file_and_no_temporary(tmp_path, sets, monkeypatch):
    path = write(tmp_path / "s.hdf5", sets)
    before = path.read_bytes()
    real = h5py.Group.create_dataset

    def failing(self, name, *args, **kw):
        if name == "Velocities":
            raise OSError("disk full (injected)")
        return real(self, name, *args, **kw)

    monkeypatch.setattr(h5py.Group, "create_dataset", failing)
    with pytest.raises(OSError, match="injected"):
        write(tmp_path / "s.hdf5", {"dm": plummer(10, seed=9)}, time=2.0)
    monkeypatch.undo()
    assert [p.name for p in tmp_path.iterdir()] == ["s.hdf5"]
    assert path.read_bytes() == before
    assert len(read_snapshot(path)["dm"]) == len(sets["dm"])


# --------------------------------------------------------------------------- bad input


def _gas_without(field):
    p = Particles(4, fields=[f for f in ("u", "rho", "h") if f != field], position=np.eye(4, 3), mass=1.0)
    return {"gas": p}


def _nan_position():
    p = plummer(5, seed=1)
    p.raw("position")[2, 1] = np.nan  # a code wrote past validation
    return {"dm": p}


def _negative_id():
    return {"dm": Particles(2, id=[3, -1])}


def _shared_ids():
    p = plummer(5, seed=1)
    return {"dm": p, "stars": p.copy()}


@pytest.mark.parametrize("parts, kw, err, match", [
    ([1, 2], {}, SnapshotError, "must map GADGET types"),
    ({"gaz": plummer(3)}, {}, SnapshotError, "unknown particle type 'gaz'"),
    ({7: plummer(3)}, {}, SnapshotError, "type 7 is neither"),
    ({1: np.zeros((3, 3))}, {}, SnapshotError, "must be a codes.Particles set"),
    ({1: Particles(0)}, {}, SnapshotError, "no particles to write"),
    (_nan_position, {}, ParticleError, "particle 2 has a non-finite position"),
    ({1: plummer(3)}, {"converter": None}, SnapshotError, "no unit converter.*pass converter=nbody_units"),
    ({1: plummer(3)}, {"converter": "kpc"}, SnapshotError, "converter must come from"),
    (lambda: _gas_without("rho"), {}, SnapshotError, r"no field 'rho' \(Density\).*add_field\('rho'\)"),
    (_negative_id, {}, SnapshotError, "negative id; GADGET ParticleIDs are unsigned"),
    (_shared_ids, {}, SnapshotError, "ids repeat across types"),
    ({1: plummer(3)}, {"units": "cgs"}, SnapshotError, "units='cgs'; choose one of"),
    ({1: plummer(3)}, {"time": 3 * u.kg}, SnapshotError, "time: got kg"),
    ({1: plummer(3)}, {"time": np.nan}, SnapshotError, "time must be one finite value"),
    ({1: plummer(3)}, {"box_size": -1.0}, SnapshotError, "box_size must be one finite value >= 0"),
    ({1: plummer(3)}, {"metadata": {"x": object()}}, SnapshotError, "metadata must be a JSON-serialisable"),
    ({1: plummer(3)}, {"metadata": ["scene"]}, SnapshotError, "metadata must be a dict"),
])
def test_bad_input_is_refused_before_any_file_is_touched(tmp_path, parts, kw, err, match):
    parts = parts() if callable(parts) else parts
    with pytest.raises(err, match=match):
        write(tmp_path / "s.hdf5", parts, **kw)
    assert list(tmp_path.iterdir()) == []


def test_missing_directory(tmp_path):
    with pytest.raises(SnapshotError, match="does not exist; create it first"):
        write(tmp_path / "no" / "s.hdf5", {1: plummer(3)})


# --------------------------------------------------------------------------- bad files


@pytest.fixture
def good(tmp_path, sets):
    return write(tmp_path / "s.hdf5", sets)


def _truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _garbage(path):
    path.write_bytes(b"not an HDF5 file at all" * 10)


def _edit(fn):
    def apply(path):
        with h5py.File(path, "r+") as f:
            fn(f)
    return apply


@pytest.mark.parametrize("damage, match", [
    (_truncate, "not a readable HDF5 file, truncated or corrupt"),
    (_garbage, "not a readable HDF5 file"),
    (_edit(lambda f: f["FastBridge"].attrs.__setitem__("layout_version", 99)), "layout version 99, this reader reads"),
    (_edit(lambda f: f.__delitem__("FastBridge")), "not written by codes.io.write_snapshot"),
    (_edit(lambda f: f["PartType0"].__delitem__("Density")), "/PartType0/Density \\(rho\\) is missing"),
    (_edit(lambda f: f.__delitem__("PartType4")), "/PartType4 is missing"),
    (_edit(lambda f: f["Header"].attrs.__delitem__("Time")), "/Header has no attribute 'Time'"),
    (_edit(lambda f: f["Header"].attrs.__setitem__("NumPart_ThisFile", np.array([1, 0, 0, 0, 0, 0], np.int32))),
     "has shape .*NumPart_ThisFile says"),
])
def test_damaged_files_are_refused_naming_file_and_fix(good, damage, match):
    damage(good)
    with pytest.raises(SnapshotError, match=match) as exc:
        read_snapshot(good)
    assert str(good) in str(exc.value)


def test_missing_file(tmp_path):
    with pytest.raises(SnapshotError, match="no such file"):
        read_snapshot(tmp_path / "none.hdf5")
    assert issubclass(SnapshotError, CodeError)


# --------------------------------------------------------------------------- readers


def _expected(sets):
    """Counts, positions in kpc and masses in g: each library has its own solar mass (astropy's IAU
    nominal value, yt's and pynbody's differ by ~3e-6), so masses are compared in the file's cgs."""
    return {name: (len(p), p.raw("position") * CONV.length_si / (1 * u.kpc).si.value,
                   p.raw("mass") * CONV.mass_si * 1e3) for name, p in sets.items()}  # masses in g (see below)


def test_pynbody_reads_counts_kpc_masses_and_time(tmp_path, sets):
    import pynbody
    path = write(tmp_path / "s.hdf5", sets)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Unable to infer units from HDF attributes")  # no EAGLE VarDescription
        f = pynbody.load(str(path))
        rel = tol("io.reader_rel")
        for name, fam in (("gas", f.gas), ("dm", f.dm), ("stars", f.star)):
            n, pos, mass = _expected(sets)[name]
            assert len(fam) == n
            np.testing.assert_allclose(fam["pos"].in_units("kpc"), pos, rtol=rel)
            np.testing.assert_allclose(fam["mass"].in_units("g"), mass, rtol=rel)
        # no a or h factor: the unit converts to kpc the same at any a and h
        exact = tol("io.attr_rel")
        for arr, unit in ((f["pos"], "kpc"), (f["vel"], "km s^-1"), (f["mass"], "Msol")):
            assert arr.units.ratio(unit, a=0.5, h=0.7) == pytest.approx(arr.units.ratio(unit, a=1, h=1), rel=exact)
        assert f.properties["time"].in_units("Myr") == pytest.approx(T_CODE * CONV.time_si / (1 * u.Myr).to_value(u.s),
                                                                        rel=rel)
        assert f.properties["h"] == 1 and f.properties["a"] == 1


def test_yt_reads_counts_kpc_masses_and_time(tmp_path, sets):
    import yt
    rel = tol("io.reader_rel")
    for units in ("gadget", "code"):
        path = write(tmp_path / f"{units}.hdf5", sets, units=units)
        with np.errstate(all="ignore"):
            if units == "gadget":  # yt assumes GADGET's units whatever the file says
                ds = yt.load(str(path))
            else:  # the docs/io.md recipe for code-unit files
                with h5py.File(path, "r") as f:
                    a = f["Parameters"].attrs
                    base = {k: float(a[k]) for k in UNITS} | {"specific_energy": (float(a[UNITS[2]]) ** 2, "cm**2/s**2")}
                ds = yt.load(str(path), unit_base=base)
            assert not ds.cosmological_simulation and ds.hubble_constant == 1 and ds.current_redshift == 0
            assert str(ds.length_unit.units) in ("kpc", "cm")  # physical, not comoving kpccm/h
            ad = ds.all_data()
            for name, ptype in (("gas", "PartType0"), ("dm", "PartType1"), ("stars", "PartType4")):
                n, pos, mass = _expected(sets)[name]
                assert ds.particle_type_counts[ptype] == n
                np.testing.assert_allclose(_by_id(ad, ptype, sets[name], "Coordinates", "kpc"), pos, rtol=rel)
                if units == "gadget":  # yt's "1e10 Msun" is 1e10 of its own Msun, 3e-6 off astropy's
                    mass = mass / (1 * u.Msun).cgs.value
                np.testing.assert_allclose(_by_id(ad, ptype, sets[name], "Masses", "Msun" if units == "gadget" else "g"),
                                           mass, rtol=rel)
            u_gas = _by_id(ad, "PartType0", sets["gas"], "InternalEnergy", "km**2/s**2")
            np.testing.assert_allclose(u_gas, sets["gas"].raw("u") * (CONV.length_si / CONV.time_si / 1e3) ** 2,
                                       rtol=rel)
            assert ds.current_time.to_value("s") == pytest.approx(T_CODE * CONV.time_si, rel=rel)


def _by_id(ad, ptype, p, field, unit):
    """yt's values of ``field`` put back into the order of ``p`` (yt reads in its own index order)."""
    ids = ad[ptype, "ParticleIDs"].d.astype(np.int64)
    order = np.argsort(ids)
    at = np.searchsorted(ids[order], p.raw("id"))
    return ad[ptype, field].to_value(unit)[order[at]]
