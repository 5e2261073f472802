"""A galaxy run's snapshot in third-party readers: counts per type, positions in kpc, the time."""

import warnings

import astropy.units as u
import h5py
import numpy as np
import pytest
from helpers import tol

from bridge.scenes import galaxy
from codes.io import read_snapshot


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("galaxy")
    r = galaxy.run(n=300, t_end=0.5, outputs=1, snapshots=str(out))
    return r, out / "snap_001.hdf5"


def test_galaxy_snapshot_reads_back_with_units(run):
    r, path = run
    snap = read_snapshot(path)
    halo, stars, gas = galaxy.components(300)
    assert [len(snap[k]) for k in (0, 1, 4)] == [gas, halo, stars]
    assert snap.time.to_value(u.Myr) == pytest.approx(r["t_end"] * r["parameters"]["time_unit_Myr"], rel=1e-12)
    assert snap.metadata["scene"] == "galaxy" and snap.metadata["integrator"] == "fast"
    with h5py.File(path, "r") as f:
        assert list(f["Header"].attrs["NumPart_ThisFile"]) == [gas, halo, 0, 0, stars, 0]
        # GADGET's SmoothingLength is the kernel's support radius (W = 0 beyond it): 2h, in kpc
        h_kpc = snap[0].h.to_value(u.kpc)
        np.testing.assert_allclose(f["PartType0/SmoothingLength"][...], 2 * h_kpc, rtol=1e-14)


def test_galaxy_snapshot_loads_in_pynbody_with_counts_kpc_and_time(run):
    import pynbody
    r, path = run
    ours = read_snapshot(path)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Unable to infer units from HDF attributes")  # no EAGLE VarDescription
        f = pynbody.load(str(path))
        halo, stars, gas = galaxy.components(300)
        assert (len(f.gas), len(f.dm), len(f.star)) == (gas, halo, stars)
        for fam, t in ((f.gas, 0), (f.dm, 1), (f.star, 4)):
            order = np.argsort(np.asarray(fam["iord"]))
            mine = np.argsort(ours[t].raw("id"))
            np.testing.assert_allclose(np.asarray(fam["pos"].in_units("kpc"))[order],
                                       ours[t].position.to_value(u.kpc)[mine], rtol=tol("io.reader_rel"))
        assert f.properties["time"].in_units("Myr") == pytest.approx(
            r["t_end"] * r["parameters"]["time_unit_Myr"], rel=tol("io.reader_rel"))


def test_galaxy_snapshot_loads_in_yt_with_counts_kpc_and_time(run):
    import yt
    r, path = run
    ours = read_snapshot(path)
    with np.errstate(all="ignore"):
        ds = yt.load(str(path))
        ad = ds.all_data()
        halo, stars, gas = galaxy.components(300)
        for ptype, n, t in (("PartType0", gas, 0), ("PartType1", halo, 1), ("PartType4", stars, 4)):
            assert ds.particle_type_counts[ptype] == n
            ids = np.asarray(ad[ptype, "ParticleIDs"]).astype(np.int64)
            pos = np.asarray(ad[ptype, "Coordinates"].to("kpc"))[np.argsort(ids)]
            mine = ours[t].position.to_value(u.kpc)[np.argsort(ours[t].raw("id"))]
            np.testing.assert_allclose(pos, mine, rtol=tol("io.reader_rel"))
        assert ds.current_time.to_value("Myr") == pytest.approx(
            r["t_end"] * r["parameters"]["time_unit_Myr"], rel=tol("io.reader_rel"))
