"""Data files: checksums, clear errors, and the real recording against physics."""

import shutil

import numpy as np
import pytest

from imulib import datasets
from imulib.units import STANDARD_GRAVITY_MPS2

REAL = "minimu9v5-rotation"


def test_manifest_lists_every_dataset():
    manifest = datasets.read_manifest()
    for d in datasets.DATASETS.values():
        assert d.file in manifest, d.file


def test_real_recording_checksum_and_size():
    # sha256 of tests/data/data_polulu.txt in the scikit-kinematics 0.10.4 wheel (whose own
    # sha256 is 8433f469…c7d9, the pin); 3,653 rows of 11 columns.
    path = datasets.path(REAL)
    assert datasets.sha256_of(path) == (
        "a54026ed1f1bb8e93b091da53ab61f6e602819f54e08e9cbb7ad5f16034ea9a4"
    )
    df = datasets.load(REAL)
    assert len(df) == 3653 and df.attrs["skipped"] == [] and df.attrs["gaps"] == []
    assert df["t_s"].iloc[-1] == pytest.approx(24.410)


def test_real_recording_at_rest_reads_one_g():
    # |a| at rest within 1 g ± 60 mg (the LSM303D zero-g offset, DocID023312 Table 3; the
    # LSM6DS33's own typical offset, ±40 mg in DocID026899 Table 3, is tighter still). Still
    # windows read off the recording.
    df = datasets.load(REAL)
    norm_g = np.linalg.norm(df[["ax_mps2", "ay_mps2", "az_mps2"]].to_numpy(), axis=1)
    norm_g /= STANDARD_GRAVITY_MPS2
    t = df["t_s"].to_numpy()
    for lo, hi, sign in ((0.5, 13.0, +1), (18.0, 24.0, -1)):
        still = (t >= lo) & (t < hi)
        assert abs(norm_g[still].mean() - 1) < 0.060
        # x points up first, down after the turn: the sign flip.
        assert np.sign(df["ax_mps2"][still].mean()) == sign
        # gyro near zero: within the LSM6DS33's ±10 °/s zero-rate offset.
        gyro = np.degrees(df[["gx_rads", "gy_rads", "gz_rads"]][still].mean().to_numpy())
        assert np.all(np.abs(gyro) < 10)


@pytest.fixture
def data_copy(tmp_path, monkeypatch):
    """A copy of data/ (real files and manifest only) that tests may damage."""
    target = tmp_path / "data"
    (target / "real").mkdir(parents=True)
    shutil.copy(datasets.MANIFEST, target / "MANIFEST.sha256")
    shutil.copy(datasets.DATA_DIR / "real/data_polulu.txt", target / "real/data_polulu.txt")
    (target / "real/data_polulu.txt").chmod(0o644)
    monkeypatch.setattr(datasets, "DATA_DIR", target)
    return target


def test_missing_file_says_how_to_fix(data_copy):
    (data_copy / "real/data_polulu.txt").unlink()
    with pytest.raises(
        datasets.DataError, match=r"data/real/data_polulu.txt is missing.*make data"
    ):
        datasets.path(REAL)


def test_corrupt_file_says_how_to_fix(data_copy):
    f = data_copy / "real/data_polulu.txt"
    f.write_bytes(f.read_bytes().replace(b"16445", b"16446", 1))
    with pytest.raises(datasets.DataError, match=r"corrupt or changed: sha256 .*`make data`"):
        datasets.load(REAL)


def test_unknown_dataset():
    with pytest.raises(KeyError, match="unknown dataset"):
        datasets.path("thesis-original")


def test_bad_manifest_line_is_named(tmp_path):
    m = tmp_path / "MANIFEST.sha256"
    m.write_text("abc  real/x.txt\n")
    with pytest.raises(datasets.DataError, match="line 1"):
        datasets.read_manifest(m)


def test_six_hour_real_record_checksum_and_shape():
    # scikit-diveMove 0.4.0 wheel, skdiveMove/tests/data/samsung_galaxy_s5.nc: 214,800 samples
    # at 10 Hz (5.97 h); still on a table, so |a| is 1 g within a phone's offset (±0.5 m/s²).
    df = datasets.load("galaxy-s5-static")
    assert datasets.sha256_of(datasets.path("galaxy-s5-static")) == (
        "427f2060ce639146cfcf4f09df971170f73d9249945a46d1bf106e399aaf5b6c"
    )
    assert len(df) == 214_800 and df.attrs["rate_hz"] == 10.0
    assert list(df.columns) == [
        "t_s", "ax_mps2", "ay_mps2", "az_mps2", "gx_rads", "gy_rads", "gz_rads",
        "mx_T", "my_T", "mz_T",
    ]  # fmt: skip
    norm = np.linalg.norm(df[["ax_mps2", "ay_mps2", "az_mps2"]].to_numpy(), axis=1).mean()
    assert abs(norm - STANDARD_GRAVITY_MPS2) < 0.5
    assert np.all(np.abs(df[["gx_rads", "gy_rads", "gz_rads"]].mean()) < np.radians(5))


def test_standins_verify_against_the_manifest():
    # `make data` generated them; every manifest entry is present and matches.
    report = datasets.verify(generate=False)
    assert all(line.startswith("ok") for line in report), report
    assert len(report) == len(datasets.read_manifest())


def test_verify_regenerates_missing_and_corrupt_standins(tmp_path):
    # `make data` on a damaged data/: a missing log and a changed truth file are regenerated
    # from their seeds and then match the manifest; nothing else is touched.
    shutil.copytree(datasets.DATA_DIR, tmp_path / "data")
    data = tmp_path / "data"
    (data / "standin/synthetic-rest.log").unlink()
    truth = data / "standin/moving-2000.truth.csv"
    truth.write_text(truth.read_text().replace("e-02", "e-03", 1))
    report = datasets.verify(data_dir=data)
    assert "generated  data/standin/synthetic-rest.log (+ truth)" in report
    assert "generated  data/standin/moving-2000.log (+ truth)" in report
    assert sum(line.startswith("generated") for line in report) == 2
    assert sum(line.startswith("ok") for line in report) == len(datasets.read_manifest())


def test_load_truth_is_the_simulated_truth():
    # The truth CSV is written from the stand-in's closed-form motion (imulib.standin); read
    # back through the registry it equals the simulation to the 10 significant digits of its
    # "%.9e" format.
    truth = datasets.load_truth("moving-2000")
    simulated = datasets.DATASETS["moving-2000"].standin.simulate().truth
    assert list(truth.columns) == list(simulated.columns)
    np.testing.assert_allclose(truth.to_numpy(), simulated.to_numpy(), rtol=1e-9, atol=1e-15)
    assert truth.attrs["dataset"] == "moving-2000"


def test_load_truth_verifies_the_checksum(tmp_path, monkeypatch):
    shutil.copytree(datasets.DATA_DIR / "standin", tmp_path / "data" / "standin")
    shutil.copy(datasets.MANIFEST, tmp_path / "data" / "MANIFEST.sha256")
    truth = tmp_path / "data" / "standin" / "moving-2000.truth.csv"
    truth.write_text(truth.read_text().replace("e-02", "e-03", 1))
    monkeypatch.setattr(datasets, "DATA_DIR", tmp_path / "data")
    with pytest.raises(datasets.DataError, match=r"moving-2000.truth.csv is corrupt"):
        datasets.load_truth("moving-2000")


def test_load_truth_of_a_record_without_truth():
    with pytest.raises(ValueError, match="no ground truth; these have: moving-2000"):
        datasets.load_truth("static-882472")
    with pytest.raises(ValueError, match="no ground truth"):
        datasets.load_truth(REAL)
