"""SWIFT-layout export (codes.io.write_swift_snapshot): h5py-level layout, a swiftsimio load, bad input.

The layout follows the SWIFT docs ("Snapshots": /Header, /Units, per-dataset unit
exponents, /Cosmology); swiftsimio (an optional reader) must load it with units.
"""

import math
import os
import warnings

import astropy.units as u
import h5py
import numpy as np
import pytest
from helpers import tol

from codes import nbody_units
from codes.errors import ParticleError, SnapshotError
from codes.ic.galaxy import galaxy
from codes.io import write_swift_snapshot
from codes.io.swift_hdf5 import KERNEL_GAMMA

CONV = nbody_units(mass=1e10 * u.Msun, length=1 * u.kpc)
N_HALO, N_STARS, N_GAS = 200, 50, 100
T = 10 * u.Myr
# (U_M, U_L, U_t) exponents of each dataset: mass, length, time
DIMS = {"Coordinates": (1, 0), "Velocities": (1, -1), "Masses": (0, 0), "ParticleIDs": (0, 0),
        "InternalEnergies": (2, -2), "Densities": (-3, 0), "SmoothingLengths": (1, 0)}
MASS_EXP = {"Masses": 1, "Densities": 1}


def _galaxy():
    g = galaxy(N_HALO, N_STARS, N_GAS, seed=1, converter=CONV)
    g.gas.add_field("rho")  # the IC has u and h; give rho its SPH value at h: (4 pi / 3) (2h)^3 rho / m = 58
    g.gas.rho = g.gas.raw("mass") * 58.0 / (4.0 * np.pi / 3.0 * (2.0 * g.gas.raw("h")) ** 3)
    return g


@pytest.fixture(scope="module")
def snap(tmp_path_factory):
    g = _galaxy()
    path = tmp_path_factory.mktemp("swift") / "snap_swift.hdf5"
    write_swift_snapshot(path, {"gas": g.gas, "dm": g.halo, "stars": g.stars}, T, CONV,
                         metadata={"scene": "galaxy", "parameters": {"seed": 1}})
    return g, path


def test_swift_layout_groups_header_units_and_datasets(snap):
    g, path = snap
    with h5py.File(path, "r") as f:
        for group in ("Header", "Units", "InternalCodeUnits", "Cosmology", "HydroScheme", "Parameters", "Code",
                      "PartType0", "PartType1", "PartType4"):
            assert group in f, group
        assert "PartType2" not in f and "PartType3" not in f and "PartType5" not in f
        h = f["Header"].attrs
        counts = [N_GAS, N_HALO, 0, 0, N_STARS, 0]
        assert list(h["NumPart_ThisFile"]) == counts and h["NumPart_ThisFile"].dtype == np.int64
        assert list(h["NumPart_Total"]) == counts and h["NumPart_Total"].dtype == np.uint32
        assert list(h["NumPart_Total_HighWord"]) == [0] * 6 and h["NumPart_Total_HighWord"].dtype == np.uint32
        assert list(h["MassTable"]) == [0.0] * 6
        # scalars are 1-element arrays (swiftsimio reads attr[0])
        assert h["Time"].shape == (1,) and h["Time"][0] == pytest.approx(T.to_value(u.Gyr), rel=tol("io.attr_rel"))
        assert list(h["BoxSize"]) == [0.0] * 3
        assert h["Dimension"][0] == 3 and h["Scale-factor"][0] == 1.0 and h["Redshift"][0] == 0.0
        assert h["NumFilesPerSnapshot"][0] == 1 and h["OutputType"] == "FullVolume"
        assert h["Code"] == "fastbridge" and h["RunName"] == "galaxy"
        assert f["Cosmology"].attrs["Cosmological run"][0] == 0
        assert f["Parameters"].attrs["InitialConditions:periodic"] == "0"
        assert f["HydroScheme"].attrs["Kernel function"] == "Cubic spline (M4)"

        units = f["Units"].attrs
        cgs = {"M": (1e10 * u.Msun).to_value(u.g), "L": u.kpc.to(u.cm), "t": u.Gyr.to(u.s), "I": 1.0, "T": 1.0}
        for sym, name in (("M", "mass"), ("L", "length"), ("t", "time"), ("I", "current"), ("T", "temperature")):
            value = units[f"Unit {name} in cgs (U_{sym})"]
            assert value.shape == (1,) and value[0] == pytest.approx(cgs[sym], rel=tol("io.attr_rel"))
        code_units = f["InternalCodeUnits"].attrs
        assert code_units["Unit time in cgs (U_t)"][0] == pytest.approx(CONV.time_si, rel=tol("io.attr_rel"))

        for t, n in ((0, N_GAS), (1, N_HALO), (4, N_STARS)):
            g_ = f[f"PartType{t}"]
            names = set(DIMS) if t == 0 else {"Coordinates", "Velocities", "Masses", "ParticleIDs"}
            assert names <= set(g_), (t, sorted(g_))
            for name in names:
                ds = g_[name]
                assert ds.shape[0] == n
                assert ds.dtype == (np.uint64 if name == "ParticleIDs" else np.float64), name
                a = ds.attrs
                l_exp, t_exp = DIMS[name]
                m_exp = MASS_EXP.get(name, 0)
                exps = {"U_M": m_exp, "U_L": l_exp, "U_t": t_exp, "U_I": 0, "U_T": 0}
                for k, e in exps.items():
                    assert a[f"{k} exponent"].shape == (1,) and a[f"{k} exponent"][0] == e, (name, k)
                assert a["a-scale exponent"][0] == 0 and a["h-scale exponent"][0] == 0
                factor = cgs["M"] ** m_exp * cgs["L"] ** l_exp * cgs["t"] ** t_exp
                key = "Conversion factor to CGS (not including cosmological corrections)"
                assert a[key][0] == pytest.approx(factor, rel=tol("swift_io.value_rel")), name
        assert f["PartType0/Densities"].attrs["Expression for physical CGS units"] == "U_M U_L^-3 [ g cm^-3 ]"
        # SWIFT's h: the kernel's support H = gamma h; ours is H = 2h (cubic spline: gamma = sqrt(10/3))
        np.testing.assert_allclose(f["PartType0/SmoothingLengths"][...] * KERNEL_GAMMA["cubic"] / 2,
                                   g.gas.h.to_value(u.kpc), rtol=tol("swift_io.value_rel"))
        assert KERNEL_GAMMA["cubic"] == pytest.approx(1.825742, abs=1e-6)  # SWIFT's src/kernel_hydro.h
        np.testing.assert_array_equal(f["PartType4/ParticleIDs"][...], g.stars.raw("id"))


def test_swift_snapshot_loads_in_swiftsimio_with_units(snap):
    import swiftsimio
    g, path = snap
    rel = tol("swift_io.value_rel")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no unit or cosmology warning from the reader
        d = swiftsimio.load(str(path))
        md = d.metadata
        assert (md.n_gas, md.n_dark_matter, md.n_stars, md.n_black_holes) == (N_GAS, N_HALO, N_STARS, 0)
        assert md.present_group_names == ["gas", "dark_matter", "stars"]
        assert md.cosmology is None and float(md.scale_factor) == 1.0
        assert md.time.to_value("Myr") == pytest.approx(T.to_value(u.Myr), rel=rel)
        for part, ours in ((d.gas, g.gas), (d.dark_matter, g.halo), (d.stars, g.stars)):
            assert len(part.particle_ids) == len(ours)
            np.testing.assert_array_equal(part.particle_ids.to_value("dimensionless"), ours.raw("id"))
            np.testing.assert_allclose(part.coordinates.to_value("kpc"), ours.position.to_value(u.kpc), rtol=rel)
            np.testing.assert_allclose(part.masses.to_value("Msun"), ours.mass.to_value(u.Msun), rtol=rel)
            np.testing.assert_allclose(part.velocities.to_value("kpc/Gyr"), ours.velocity.to_value(u.kpc / u.Gyr),
                                       rtol=rel, atol=rel * np.abs(ours.velocity.to_value(u.kpc / u.Gyr)).max())
        np.testing.assert_allclose(d.gas.internal_energies.to_value("kpc**2/Gyr**2"),
                                   g.gas.u.to_value(u.kpc**2 / u.Gyr**2), rtol=rel)
        np.testing.assert_allclose(d.gas.densities.to_value("Msun/kpc**3"),
                                   g.gas.rho.to_value(u.Msun / u.kpc**3), rtol=rel)
        np.testing.assert_allclose(d.gas.smoothing_lengths.to_value("kpc") * KERNEL_GAMMA["cubic"] / 2,
                                   g.gas.h.to_value(u.kpc), rtol=rel)
        # km/s goes through unyt's kpc, 1.7e-10 from astropy's (docs/io.md)
        np.testing.assert_allclose(d.stars.velocities.to_value("km/s"), g.stars.velocity.to_value(u.km / u.s),
                                   rtol=tol("io.reader_rel"), atol=1e-8)


def _bad_input(case):
    """(parts_by_type, time, keywords, error, text the message names) for one bad input."""
    g = _galaxy()
    if case == "gas without rho":
        return {"gas": galaxy(N_HALO, N_STARS, N_GAS, seed=1, converter=CONV).gas}, T, {}, SnapshotError, "'rho'"
    if case == "GADGET disk type":
        return {"disk": g.stars}, T, {}, SnapshotError, "PartType2"
    if case == "unknown kernel":
        return {"gas": g.gas}, T, {"kernel": "gaussian"}, SnapshotError, "kernel"
    if case == "time in kg":
        return {"stars": g.stars}, 1 * u.kg, {}, SnapshotError, "time"
    if case == "non-finite u":
        g.gas.raw("u")[3] = np.nan
        return {"gas": g.gas}, T, {}, ParticleError, "u"
    assert case == "repeated ids"
    g.halo.raw("id")[:N_STARS] = g.stars.raw("id")
    return {"stars": g.stars, "dm": g.halo}, T, {}, SnapshotError, "ids repeat"


@pytest.mark.parametrize("case", ["gas without rho", "GADGET disk type", "unknown kernel", "time in kg",
                                  "non-finite u", "repeated ids"])
def test_swift_bad_input_fails_before_the_file_is_touched(tmp_path, case):
    path = tmp_path / "snap.hdf5"
    write_swift_snapshot(path, {"stars": _galaxy().stars}, T, CONV)
    before = path.read_bytes()
    sets, time, kwargs, exc, needle = _bad_input(case)
    with pytest.raises(exc, match=needle):
        write_swift_snapshot(path, sets, time, CONV, **kwargs)
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["snap.hdf5"]  # no temporary left behind


def test_kernel_gamma_is_sqrt_of_dehnen_aly_ratios():
    # SWIFT's src/kernel_hydro.h (3D): 1.825742, 1.936492, 2.207940
    assert [round(KERNEL_GAMMA[k], 6) for k in ("cubic", "wendland_c2", "wendland_c4")] == [
        1.825742, 1.936492, 2.207940]
    assert math.isclose(KERNEL_GAMMA["cubic"] ** 2, 10 / 3)
