"""Damaged recordings of every format through ``tacit convert``: seeded truncations, flipped
bytes and zeroed blocks. What the reader can detect is bad input (exit 2, one line naming the
file, nothing written); damage that no structure reveals reads as data (exit 0); never exit 1."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from readers_truth import truth
from test_readers_hdf5 import robomimic
from test_readers_motive import motive
from test_readers_rosbag import bag_path, write_bag

from tacit.cli import main
from tacit.core.trajectory import Trajectory

FORMATS = ("ros1", "sqlite3", "mcap", "hdf5", "motive", "csv", "npz")
DAMAGE = ("truncate", "flip", "zero")
SEEDS = range(6)


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    root = tmp_path_factory.mktemp("sources")
    out = {}
    for storage in ("ros1", "sqlite3", "mcap"):
        topics = {"/p": "geometry_msgs/msg/PoseStamped"}
        out[storage] = write_bag(bag_path(root, storage, f"b_{storage}"), storage, topics)
    out["hdf5"] = robomimic(root / "r.hdf5")
    motive(root / "m.csv")
    out["motive"] = root / "m.csv"
    t, p, q = truth()
    for name in ("csv", "npz"):
        Trajectory(t, p, q).write(root / f"d.{name}")
        out[name] = root / f"d.{name}"
    return out


def damaged(data: bytes, kind: str, rng: np.random.Generator) -> bytes:
    """``data`` cut at a random byte, with 8 random bytes flipped, or a 512-byte block zeroed."""
    b = bytearray(data)
    if kind == "truncate":
        return bytes(b[: int(rng.integers(0, len(b)))])
    if kind == "flip":
        for k in rng.integers(0, len(b), 8):
            b[k] ^= int(rng.integers(1, 256))
        return bytes(b)
    start = int(rng.integers(0, len(b)))
    b[start : start + 512] = bytes(len(b[start : start + 512]))
    return bytes(b)


def convert(src, out, capsys) -> tuple[int, str]:
    capsys.readouterr()
    try:
        code = main(["convert", str(src), "--out", str(out)])
    except SystemExit as stop:
        code = stop.code
    return code, capsys.readouterr().err


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("kind", DAMAGE)
def test_damaged_recordings_are_bad_input_or_data_never_internal(
    sources, fmt, kind, tmp_path, capsys
):
    src = sources[fmt]
    codes = []
    for seed in SEEDS:
        rng = np.random.default_rng([seed, FORMATS.index(fmt), DAMAGE.index(kind)])
        work = tmp_path / f"s{seed}"
        work.mkdir()
        copy = work / src.name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, copy)
        files = [copy] if copy.is_file() else sorted(f for f in copy.iterdir())
        target = files[int(rng.integers(0, len(files)))]  # a ROS 2 bag's metadata too
        target.write_bytes(damaged(target.read_bytes(), kind, rng))
        out = work / "demo.csv"
        code, err = convert(copy, out, capsys)
        assert code in (0, 2), (seed, err)
        if code == 2:
            assert err.count("\n") == 1 and str(copy) in err, (seed, err)
            assert "internal error" not in err and not out.exists(), (seed, err)
        codes.append(code)
    if kind == "truncate" and fmt in ("ros1", "sqlite3", "mcap", "hdf5", "npz"):
        assert 2 in codes  # a cut binary file is detected at least sometimes


def test_a_malformed_sqlite_bag_names_the_file(sources, tmp_path, capsys):
    bag = tmp_path / "bag"
    shutil.copytree(sources["sqlite3"], bag)
    (db,) = bag.glob("*.db3")
    data = bytearray(db.read_bytes())
    data[4096:8192] = bytes(4096)  # the second page: the messages table's b-tree
    db.write_bytes(bytes(data))
    code, err = convert(bag, tmp_path / "demo.csv", capsys)
    assert code == 2, err
    assert err.startswith("tacit convert: ") and "not a readable ROS bag" in err
    assert str(bag) in err and err.count("\n") == 1
    assert not (tmp_path / "demo.csv").exists()
