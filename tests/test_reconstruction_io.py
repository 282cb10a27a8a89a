"""Joint trajectory CSV: round trip, column order, and bad input named by file, line, column."""

from __future__ import annotations

import numpy as np
import pytest

from tacit.core.errors import InputError
from tacit.reconstruction.io import read_joint_csv, write_joint_csv

NAMES = ["j1", "j2", "j3"]


def test_round_trip_to_1e_10_rad(tmp_path):
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 2.0, 0.05)
    q = rng.uniform(-3.0, 3.0, (len(t), 3))
    path = tmp_path / "out" / "optimized.csv"
    write_joint_csv(path, t, q, NAMES)
    assert path.read_text().splitlines()[0] == "t,j1,j2,j3"
    t2, q2, names = read_joint_csv(path, NAMES)
    assert names == NAMES
    np.testing.assert_allclose(t2, t, atol=1e-6)
    np.testing.assert_allclose(q2, q, atol=1e-10)
    # asking for another column order returns q in that order
    _, q3, _ = read_joint_csv(path, ["j3", "j1", "j2"])
    np.testing.assert_array_equal(q3, q2[:, [2, 0, 1]])


def test_failed_write_leaves_nothing(tmp_path):
    path = tmp_path / "cloned.csv"
    with pytest.raises(ValueError):
        write_joint_csv(path, np.arange(3.0), np.zeros((3, 2)), NAMES)
    with pytest.raises(ValueError):
        write_joint_csv(path, np.arange(2.0), np.array([[0, 0, np.nan]] * 2), NAMES)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "text, where, what",
    [
        ("x,j1,j2,j3\n0,0,0,0\n", ":1", "header"),
        ("t,j1,j2\n0,0,0\n", ":1", "missing"),
        ("t,j1,j2,j3\n0,0,0,0\n0.1,0,abc,0\n", ":3:3", "'j2'"),
        ("t,j1,j2,j3\n0,0,0,0\n0.1,0,0\n", ":3", "4 columns"),
        ("t,j1,j2,j3\n0,0,0,0\n\n0,1,1,1\n", ":4", "increasing"),
    ],
)
def test_bad_files_name_line_and_column(tmp_path, text, where, what):
    path = tmp_path / "q.csv"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        read_joint_csv(path, NAMES)
    assert f"q.csv{where}" in str(info.value) and what in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_joint_csv(tmp_path / "none.csv")
