"""Surfaces in any pose: the free side is the side the demonstration is on; tilted tables, walls
and leaning boards are ordinary surfaces from extraction to the optimiser."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tacit.cli import main
from tacit.features.detect import detect
from tacit.features.evaluate import evaluate
from tacit.features.io import Feature
from tacit.features.truth import label
from tacit.perception.surfaces import Surface, demo_side, extract_surfaces, face_demo, load_scene
from tacit.perception.synthetic import simulate


def _table(normal_sign: float = 1.0) -> Surface:
    return Surface(
        "t",
        np.array([0.0, 0.0, normal_sign]),
        np.array([0.5, 0.0, 0.0]),
        np.array([[1.0, 0.0, 0.0], [0.0, normal_sign, 0.0]]),
        np.array([[-0.2, 0.2], [-0.1, 0.3]]),
        100,
    )


def test_a_surface_seen_from_behind_is_turned_to_the_demo():
    upside_down = _table(-1.0)
    rng = np.random.default_rng(0)
    demo = np.column_stack(
        [rng.uniform(0.3, 0.7, 200), rng.uniform(-0.3, 0.1, 200), rng.uniform(0.01, 0.2, 200)]
    )
    assert demo_side(upside_down, demo) == -1 and demo_side(_table(), demo) == 1
    turned = upside_down.facing(demo)
    np.testing.assert_allclose(turned.normal, [0, 0, 1])
    np.testing.assert_allclose(np.cross(*turned.axes), turned.normal, atol=1e-12)
    # the same rectangle: every point inside one is inside the other
    probe = rng.uniform([0.2, -0.5, 0.0], [0.8, 0.5, 0.0], (500, 3))
    np.testing.assert_array_equal(turned.contains(probe), upside_down.contains(probe))
    np.testing.assert_allclose(turned.signed_distance(demo), -upside_down.signed_distance(demo))
    # dicts (a features file's surfaces) are turned the same way, their other keys kept
    doc = {**upside_down.to_dict(), "note": "kept"}
    (faced,) = face_demo([doc], demo)
    assert faced["note"] == "kept"
    np.testing.assert_allclose(faced["normal"], turned.normal)
    np.testing.assert_allclose(faced["axes"], turned.axes)
    np.testing.assert_allclose(faced["extent"], turned.extent)
    # a demo that never passes over the surface does not decide
    far = demo + [3.0, 0.0, 0.0]
    assert demo_side(upside_down, far) == 0 and face_demo([upside_down], far)[0] is upside_down


def test_an_easel_extracted_facing_away_is_found_from_the_demo_side():
    """write_easel seed 3: the board leans so that the cloud alone turns its normal away from
    the pen; facing the demo restores the three strokes of contact."""
    sim = simulate("write_easel", seed=3, rate=60.0)
    raw = extract_surfaces(sim.scene_points)
    board = next(s for s in raw if abs(s.normal[2]) < 0.9)
    true_board = next(s for s in sim.surfaces if s["id"] == "board")
    assert board.normal @ true_board["normal"] < -0.99  # extraction alone: the wrong side
    faced = extract_surfaces(sim.scene_points, demo=sim.demo.position)
    board = next(s for s in faced if abs(s.normal[2]) < 0.9)
    assert board.normal @ true_board["normal"] > 0.999
    truth = [Feature.from_dict(f) for f in label(sim.clean, sim.surfaces, sim.segments)]
    for surfaces in (raw, faced):  # detect faces the surfaces itself
        score = evaluate(truth, detect(sim.demo, surfaces))["surface_proximity"]
        assert (score.tp, score.fp, score.fn) == (3, 0, 0)


def test_load_scene_faces_a_surfaces_file_to_the_demo(tmp_path):
    path = tmp_path / "surfaces.json"
    doc = {"format": "tacit.surfaces", "version": 1, "surfaces": [_table(-1.0).to_dict()]}
    path.write_text(json.dumps(doc))
    demo = np.array([[0.5, 0.0, 0.1], [0.55, 0.05, 0.12]])
    assert load_scene(path)[0].normal[2] == -1.0
    assert load_scene(path, demo=demo)[0].normal[2] == 1.0


def test_a_wipe_on_a_table_tilted_47_deg_holds_its_contact_end_to_end(tmp_path):
    """simulate -> detect (surfaces from the cloud) -> approve -> compile -> reconstruct: the
    optimiser holds the tilted surface contact (docs/formats.md), the plane is the true one."""
    run = lambda *argv: main([str(a) for a in argv])  # noqa: E731
    assert run("simulate", "wipe_tilted", "--seed", 4, "--out", tmp_path) == 0
    true_normal = json.loads((tmp_path / "labels.json").read_text())["surfaces"][0]["normal"]
    assert math.degrees(math.acos(true_normal[2])) > 45.0
    assert run("detect", tmp_path / "demo.csv", "--scene", tmp_path / "scene.ply",
               "--out", tmp_path / "features.json") == 0  # fmt: skip
    features = json.loads((tmp_path / "features.json").read_text())
    contacts = [f for f in features["features"] if f["kind"] == "surface_proximity"]
    assert len(contacts) == 1 and contacts[0]["t_end"] - contacts[0]["t_start"] > 8.0
    assert run("approve", tmp_path / "features.json", "--accept", contacts[0]["id"],
               "--out", tmp_path / "approved.json") == 0  # fmt: skip
    assert run("compile", tmp_path / "approved.json", "--out", tmp_path / "spec.json") == 0
    spec = json.loads((tmp_path / "spec.json").read_text())
    (contact,) = [c for c in spec["constraints"] if c["kind"] == "surface_contact"]
    assert np.dot(contact["plane"]["normal"], true_normal) > math.cos(math.radians(2.0))
    assert contact["offset"] == pytest.approx(0.015, abs=0.004)  # the sponge, 1.5 cm above
    out = tmp_path / "rec"
    assert run("reconstruct", tmp_path / "spec.json", "--demo", tmp_path / "demo.csv",
               "--no-html", "--no-plots", "--out", out) == 0  # fmt: skip
    metrics = json.loads((out / "metrics.json").read_text())
    (held,) = [c for c in metrics["optimized"]["constraints"] if c["kind"] == "surface_contact"]
    assert held["held"] and held["surface_distance_error"] < 0.003
