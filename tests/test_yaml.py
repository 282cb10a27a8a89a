"""One YAML reader (``core.fileio.read_yaml``) for every YAML file tacit reads: specs, detector
configs, primitive scripts and camera calibrations all report a syntax error as one line naming
the file, the line and the column."""

from __future__ import annotations

import pytest

from tacit.core.errors import InputError
from tacit.core.fileio import parse_yaml, read_yaml
from tacit.features.config import DetectionConfig
from tacit.perception.camera import read_calibration
from tacit.perception.synthetic import load_script

BROKEN = "a: 1\nb: [1, 2\nc: 3\n"  # the flow sequence of line 2 is never closed


def test_values_and_an_empty_file(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text("speed_below:\n  threshold: 0.05\nlist: [1, 2.5]\n", encoding="utf-8")
    assert read_yaml(path) == {"speed_below": {"threshold": 0.05}, "list": [1, 2.5]}
    assert parse_yaml("", "empty") is None
    with pytest.raises(InputError, match="file not found"):
        read_yaml(tmp_path / "missing.yaml")


def test_no_arbitrary_objects():
    with pytest.raises(InputError, match=r"^x:1:\d+: not valid YAML"):
        parse_yaml("!!python/object/apply:os.system ['true']\n", "x")


@pytest.mark.parametrize(
    "read",
    [read_yaml, DetectionConfig.load, load_script, read_calibration],
    ids=lambda f: f.__name__,
)
def test_every_reader_names_file_line_and_column(tmp_path, read):
    path = tmp_path / "broken.yaml"
    path.write_text(BROKEN, encoding="utf-8")
    with pytest.raises(InputError) as info:
        read(path)
    assert str(info.value).startswith(f"{path}:3:")  # where the parser gave up
    assert "not valid YAML" in str(info.value) and "\n" not in str(info.value)


def test_a_config_read_through_it(tmp_path):
    path = tmp_path / "config.yml"
    path.write_text("speed_below:\n  threshold: 0.04\n", encoding="utf-8")
    assert DetectionConfig.load(path).speed_below.threshold == pytest.approx(0.04, abs=1e-12)
