"""The column names of a decoded record: quantity letter + axis + ``_`` + SI unit.

Every reader (:func:`imulib.read_log`, :func:`imulib.robot_mat.read_robot_mat`, the data
registry) writes, and every analysis reads, ``t_s`` and these names: ``ax_mps2`` (specific
force, m/s²), ``gz_rads`` (angular rate, rad/s), ``my_T`` (magnetic field, T), and for the
robot-arm records the truth ``truth_x_m`` … (position, m) and ``truth_qw`` … (orientation,
scalar first).

>>> si_column("g", "z"), ACCEL
('gz_rads', ('ax_mps2', 'ay_mps2', 'az_mps2'))
"""

from __future__ import annotations

__all__ = [
    "AXES",
    "SI_SUFFIX",
    "ROLE",
    "si_column",
    "ACCEL",
    "GYRO",
    "MAG",
    "TRUTH_POSITION",
    "TRUTH_QUATERNION",
]

AXES = ("x", "y", "z")
#: Quantity letter → the SI unit's suffix of its columns.
SI_SUFFIX = {"a": "mps2", "g": "rads", "m": "T"}
#: Quantity letter → the sensor role (the key of a record's ``attrs["sensors"]``).
ROLE = {"a": "accel", "g": "gyro", "m": "mag"}


def si_column(quantity: str, axis: str) -> str:
    """The column of ``quantity`` ("a", "g", "m") along ``axis`` ("x", "y", "z")."""
    return f"{quantity}{axis}_{SI_SUFFIX[quantity]}"


ACCEL = tuple(si_column("a", axis) for axis in AXES)
GYRO = tuple(si_column("g", axis) for axis in AXES)
MAG = tuple(si_column("m", axis) for axis in AXES)
#: The robot's truth: tool position in the robot base frame, m.
TRUTH_POSITION = ("truth_x_m", "truth_y_m", "truth_z_m")
#: The robot's truth: orientation tool → base, scalar first.
TRUTH_QUATERNION = ("truth_qw", "truth_qx", "truth_qy", "truth_qz")
