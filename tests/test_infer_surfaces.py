"""Surfaces from the motion (``tacit detect --infer-surfaces``): no scan, yet contact."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tacit.cli import main
from tacit.features.compile import compile_features
from tacit.features.config import DetectionConfig
from tacit.features.detect import detect, detect_signals, surfaces_for
from tacit.features.detectors.signals import prepare
from tacit.features.detectors.surface_inference import infer_surfaces
from tacit.features.evaluate import evaluate
from tacit.features.io import Feature, read_features
from tacit.features.truth import label
from tacit.perception.synthetic import simulate


def _truth(sim):
    return [Feature.from_dict(f) for f in label(sim.clean, sim.surfaces, sim.segments)]


@pytest.mark.parametrize(
    ("task", "seed", "true_id"),
    [("wipe_table", 0, "table"), ("write_board", 1, "board"), ("wipe_tilted", 4, "table")],
)
def test_the_wiped_or_written_plane_is_inferred_without_a_scene(task, seed, true_id):
    sim = simulate(task, seed=seed, rate=60.0)
    s = prepare(sim.demo)
    (plane,) = infer_surfaces(s, DetectionConfig())
    true = next(p for p in sim.surfaces if p["id"] == true_id)
    assert plane.inferred and plane.id == "inferred-0"
    # the plane of the reference point's path: the true plane's normal, lifted by the offset
    assert plane.normal @ true["normal"] > math.cos(math.radians(1.5))
    offset = (plane.point - true["point"]) @ np.asarray(true["normal"])
    assert offset == pytest.approx(0.015 if "wipe" in task else 0.012, abs=0.002)
    found = detect(sim.demo, infer_surfaces=True)
    contacts = [f for f in found if f.kind == "surface_proximity"]
    assert {f["surface"] for f in contacts} == {"inferred-0"}
    # the same contact stretches as the truth on the real plane, one feature per stretch
    truth = [f for f in _truth(sim) if f.kind == "surface_proximity"]
    score = evaluate(truth, contacts)["surface_proximity"]
    assert (score.tp, score.fp, score.fn) == (len(truth), 0, 0), score.matches
    assert min(m.iou for m in score.matches) > 0.85


@pytest.mark.parametrize("task", ["checkout_scan", "carry_glass", "pour", "mixed"])
def test_free_space_motion_infers_no_surface(task):
    """Straight reaches lie in planes too (two of them span one), but they are not approached
    and left like a surface; mixed (seed 1) holds no wipe."""
    sim = simulate(task, seed=1, rate=60.0)
    assert infer_surfaces(prepare(sim.demo), DetectionConfig()) == []


def test_a_scanned_surface_is_not_inferred_again():
    sim = simulate("wipe_table", seed=0, rate=60.0)
    s = prepare(sim.demo)
    surfaces = surfaces_for(s, sim.surfaces, infer=True)
    assert [x["id"] if isinstance(x, dict) else x.id for x in surfaces] == ["table"]


def test_detect_infer_surfaces_writes_them_and_compile_makes_a_contact(tmp_path):
    sim = simulate("wipe_table", seed=2, rate=30.0)
    sim.demo.write(tmp_path / "demo.csv")
    out = tmp_path / "features.json"
    argv = ["detect", str(tmp_path / "demo.csv"), "--infer-surfaces", "--out", str(out)]
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    (surface,) = doc["surfaces"]
    assert surface["inferred"] is True and surface["id"] == "inferred-0"
    assert read_features(out).surfaces[0]["inferred"] is True  # the schema takes the field
    contact = next(f for f in doc["features"] if f["kind"] == "surface_proximity")
    assert contact["surface"] == "inferred-0" and abs(contact["distance"]) < 0.002
    for f in doc["features"]:
        f["approved"] = f["id"] == contact["id"]
    spec, _ = compile_features(doc, sim.demo)
    (c,) = spec.constraints
    assert c.kind == "surface_contact" and c.surface == "inferred-0"
    np.testing.assert_allclose(c.plane.normal, [0, 0, 1], atol=0.02)
    # without the flag, no surface and no contact
    assert main(["detect", str(tmp_path / "demo.csv"), "--out", str(tmp_path / "plain.json")]) == 0
    plain = json.loads((tmp_path / "plain.json").read_text())
    assert "surfaces" not in plain
    assert not any(f["kind"] == "surface_proximity" for f in plain["features"])


def test_inference_is_repeatable():
    sim = simulate("write_board", seed=0, rate=120.0)
    s = prepare(sim.demo)
    a, b = (detect_signals(s, surfaces_for(s, infer=True)) for _ in range(2))
    assert [f.to_dict() for f in a] == [f.to_dict() for f in b]
