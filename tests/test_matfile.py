"""imulib.matfile (the numeric matrices of a MATLAB v5 file without SciPy) against
scipy.io.loadmat, the reader it stands in for: the same arrays (dtype, shape, every value) on
every robot recording and on files scipy.io.savemat writes, and None (loadmat's turn) for
anything else."""

import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest
import scipy.sparse
from scipy.io import loadmat, savemat

from imulib import datasets, robot_mat
from imulib.matfile import read_numeric

NAMES = robot_mat._VARIABLES + robot_mat._OPTIONAL


def _loadmat(source, names):
    return {k: v for k, v in loadmat(source, variable_names=names).items() if k[:2] != "__"}


def _assert_same(fast, reference):
    assert fast is not None and sorted(fast) == sorted(reference)
    for name, expected in reference.items():
        assert fast[name].dtype == expected.dtype, name
        assert fast[name].shape == expected.shape, name
        np.testing.assert_array_equal(fast[name], expected, err_msg=name)  # NaN == NaN here


ROBOT_RECORDINGS = [
    f"robot-{board.lower()}-path{n}" for board, paths in datasets.ROBOT_FILES.items() for n in paths
]


@pytest.mark.parametrize("key", ROBOT_RECORDINGS)
def test_every_robot_recording_reads_as_loadmat_reads_it(key):
    path = datasets.path(key)
    _assert_same(read_numeric(path.read_bytes(), NAMES), _loadmat(path, NAMES))


@pytest.mark.parametrize("compressed", [True, False])
def test_numeric_classes_shapes_and_skipped_variables_as_loadmat(tmp_path, compressed):
    rng = np.random.default_rng(0)
    wanted = {
        "double": rng.normal(size=(3, 7)),
        "single": rng.normal(size=(2, 5)).astype(np.float32),
        "int16": rng.integers(-3000, 3000, (4, 3)).astype(np.int16),
        "uint8": rng.integers(0, 255, (1, 9)).astype(np.uint8),
        "uint64": np.array([[2**63 + 5]], np.uint64),
        "cube": rng.normal(size=(2, 3, 4)),  # column-major with three dimensions
        "empty": np.zeros((0, 3)),
        "scalar": np.array(4.25),  # 8 bytes: a 1 × 1, its name a small element
        "tiny": np.array([[7]], np.int8),  # 1 byte: a small data element
        "with_nan": np.array([[1.0, np.nan, -np.inf]]),
    }
    skipped = {
        "text": "a char array", "cell": np.array([1, "a"], dtype=object),
        "struct": {"a": 1.0}, "sparse": scipy.sparse.eye(3, format="csc"),
        "complex": np.array([1 + 2j]), "logical": np.array([True, False]),
    }  # fmt: skip
    path = tmp_path / "m.mat"
    savemat(path, wanted | skipped, do_compression=compressed)
    _assert_same(read_numeric(path.read_bytes(), wanted), _loadmat(path, list(wanted)))
    # a name the file does not hold is simply absent, as from loadmat
    assert sorted(read_numeric(path.read_bytes(), ["double", "nowhere"])) == ["double"]


@pytest.mark.parametrize(
    "value",
    ["text", {"a": 1.0}, np.array([1, "a"], dtype=object), np.array([1 + 2j]),
     np.array([True, False]), scipy.sparse.eye(3, format="csc")],
    ids=["text", "struct", "cell", "complex", "logical", "sparse"],
)  # fmt: skip
def test_a_requested_variable_that_is_no_real_matrix_is_left_to_loadmat(tmp_path, value):
    path = tmp_path / "m.mat"
    savemat(path, {"SENSacc": value, "MATLABtime": np.ones((1, 3))})
    assert read_numeric(path.read_bytes(), NAMES) is None


def test_a_damaged_or_other_file_is_left_to_loadmat(tmp_path):
    path = tmp_path / "m.mat"
    savemat(path, {"SENSacc": np.ones((3, 50))}, do_compression=True)
    data = path.read_bytes()
    assert read_numeric(data, NAMES) is not None
    assert read_numeric(data[:-20], NAMES) is None  # truncated
    # the variable's deflate stream starts after its 8-byte tag at 128: break it past its head
    garbled = data[:150] + bytes(b ^ 0x5A for b in data[150:170]) + data[170:]
    with pytest.raises(zlib.error):  # (the damage is real, not a reader's artefact)
        zlib.decompress(garbled[136:])
    assert read_numeric(garbled, NAMES) is None
    assert read_numeric(data[:126] + b"MI" + data[128:], NAMES) is None  # big-endian
    assert read_numeric(b"MATLAB 7.3 MAT-file" + bytes(200), NAMES) is None
    twice = data + data[128:]  # the same variable again
    assert read_numeric(twice, NAMES) is None


def test_reading_a_robot_recording_imports_no_scipy():
    # the point of the module: `imulib track` on a recording must not pay scipy.io's import
    code = (
        "import sys, imulib\n"
        f"imulib.read_log({str(datasets.path('robot-mpu9150-path1'))!r}, 'robot-mat',"
        " sensor='MPU9150')\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _element(kind, data):
    """A v5 data element: its tag and data padded to 8 bytes (MAT-file format, ch. 1)."""
    return struct.pack("<II", kind, len(data)) + data + bytes(-len(data) % 8)


def test_a_double_matrix_stored_as_uint8_as_matlab_writes_small_integers(tmp_path):
    # MATLAB stores a double matrix of small integers in a narrower type (here miUINT8, 2) and
    # packs a name of up to 4 bytes into a small element; scipy.io.savemat does neither
    flags = _element(6, struct.pack("<II", 6, 0))  # miUINT32: class 6 (double), no flags
    dims = _element(5, struct.pack("<ii", 2, 3))  # miINT32: 2 × 3
    name = struct.pack("<HH", 1, 3) + b"acc\x00"  # small miINT8 element: 3 bytes
    real = _element(2, bytes([1, 2, 3, 4, 5, 250]))
    header = b"MATLAB 5.0 MAT-file, hand-made".ljust(116) + bytes(8) + b"\x00\x01IM"
    path = tmp_path / "m.mat"
    path.write_bytes(header + _element(14, flags + dims + name + real))
    fast = read_numeric(path.read_bytes(), ["acc"])
    _assert_same(fast, _loadmat(path, ["acc"]))
    np.testing.assert_array_equal(fast["acc"], [[1.0, 3.0, 5.0], [2.0, 4.0, 250.0]])
