"""A built-in task as `tacit demo` makes it: simulated, labelled by the generator's ground truth,
the task's relevant kinds approved (the demo's oracle), compiled into a spec."""

from __future__ import annotations

from tacit.features.compile import compile_features
from tacit.features.config import DetectionConfig
from tacit.features.truth import label, labels_document
from tacit.perception.synthetic import RELEVANT, simulate


def approved_spec(task: str, seed: int = 0, rate: float = 60.0):
    """(the demonstration, the compiled spec, the generator's surfaces) of ``task``."""
    sim = simulate(task, seed=seed, rate=rate, noise="default")
    config = DetectionConfig()
    labels = label(sim.clean, sim.surfaces, sim.segments, config)
    for f in labels:
        f["approved"] = f["kind"] in RELEVANT[task]
    spec, _ = compile_features(labels_document(labels, sim.surfaces, config), sim.demo)
    return sim.demo, spec, sim.surfaces
