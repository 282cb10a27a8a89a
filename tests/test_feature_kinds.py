"""The feature-kind protocol: every kind one module of ``features/kinds/``, found by
registration everywhere a kind is read (schema, detection, truth, nesting, approve, plot, tune,
the ``tacit detect`` summary), and the shipped features schema the composition of the kinds'
fragments."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from tacit.commands.detect import summary
from tacit.core.errors import InputError
from tacit.features import approve, plot, truth
from tacit.features.config import DetectionConfig
from tacit.features.detect import detect
from tacit.features.detectors.common import runs
from tacit.features.detectors.signals import prepare
from tacit.features.io import KINDS, Feature
from tacit.features.kind import FeatureKind, Setting, registry, run_order, unregister
from tacit.features.kinds import features_schema
from tacit.features.nesting import parent_kinds
from tacit.features.schemas import load_schema, shipped_schema
from tacit.perception.synthetic import MotionBuilder
from tacit.perception.synthetic.noise import noise_model, observe

MIN_RISE = 0.05  # [m] the throwaway kind's definition: the object rises this much while moving


@dataclass(frozen=True)
class LiftingConfig:
    """The throwaway kind's settings, as a kind module defines them."""

    min_rise: float = MIN_RISE  # [m]


def rises(t, z, moving, min_rise: float = MIN_RISE) -> list[tuple[float, float, float]]:
    """(t_start, t_end, rise) of every moving stretch whose net rise is at least ``min_rise``."""
    start, stop = runs(moving)
    return [
        (float(t[a]), float(t[b - 1]), float(z[b - 1] - z[a]))
        for a, b in zip(start, stop, strict=True)
        if z[b - 1] - z[a] >= min_rise
    ]


@pytest.fixture
def lifting():
    """A kind registered for one test, as a module of features/kinds/ would register it."""

    class Lifting(FeatureKind):
        kind = "lifting"
        ORDER = 130
        SCHEMA = {"required": ["rise"], "properties": {"rise": {"$ref": "#/$defs/positive"}}}
        PARENTS = ("movement",)
        COLOR = "#8c6d31"
        PLOT_AXIS = "linear"
        SUMMARY = ("rise", "m")
        SETTINGS = LiftingConfig
        TUNE = (Setting("lifting", "min_rise"),)

        def detect(self, run):
            s, c = run.signals, run.config
            moving = (s.speed >= c.motion.v_rest) & s.valid
            found = rises(s.t, s.position[:, 2], moving, c.lifting.min_rise)
            return [Feature("", self.kind, a, b, 1.0, fields={"rise": r}) for a, b, r in found]

        def truth(self, run):
            ex, c = run.signals, run.config
            found = rises(ex.t, ex.position[:, 2], ex.speed >= c.motion.v_rest, c.lifting.min_rise)
            return [{"kind": self.kind, "t_start": a, "t_end": b, "rise": r} for a, b, r in found]

        def key_figures(self, feature):
            return [f"rise {100 * feature.get('rise'):.1f} cm"]

    yield Lifting
    unregister("lifting")


@pytest.fixture(scope="module")
def lift():
    """A 20 cm lift between two rests, and the same motion as a tracker records it."""
    m = MotionBuilder([0.4, -0.2, 0.10])
    m.dwell(1.0)
    m.line([0.45, -0.1, 0.30], speed=0.15)
    m.dwell(1.0)
    clean = m.build("test")
    return clean, observe(clean, 60.0, noise_model("default"), np.random.default_rng(0))


def test_shipped_features_schema_is_the_composition_of_the_kinds():
    assert shipped_schema("features") == features_schema()
    assert load_schema("features") == features_schema()
    enum = features_schema()["$defs"]["feature"]["properties"]["kind"]["enum"]
    assert enum == list(KINDS) == list(registry())
    # every kind with extra fields has its own rule, naming its required fields
    rules = features_schema()["$defs"]["feature"]["allOf"]
    consts = [r["if"]["properties"]["kind"]["const"] for r in rules]
    assert consts == [k for k, v in registry().items() if v.fields]


def test_every_kind_owns_its_protocol():
    kinds = registry()
    assert len({k.ORDER for k in kinds.values()}) == len(kinds)  # ids order without ties
    for name, k in kinds.items():
        assert k.kind == name
        assert not k.SUMMARY[0] or k.SUMMARY[0] in (*k.fields, "peak_speed", "max_angle")
        assert set(k.PARENTS) <= set(kinds) and not any(kinds[p].PARENTS for p in k.PARENTS)
    # the detector's run order puts shaking first and the halts before the movements
    order = [k.kind for k in run_order()]
    assert order[0] == "shaking"
    assert order.index("intermediary_point") < order.index("movement")


def test_a_registered_kind_is_picked_up_everywhere(lifting, lift):
    clean, demo = lift
    # schema, nesting, plot, tune
    schema = features_schema()
    assert "lifting" in schema["$defs"]["feature"]["properties"]["kind"]["enum"]
    assert {"if": {"required": ["kind"], "properties": {"kind": {"const": "lifting"}}},
            "then": lifting.SCHEMA} in schema["$defs"]["feature"]["allOf"]  # fmt: skip
    assert parent_kinds()["lifting"] == ("movement",)
    assert plot.colors()["lifting"] == "#8c6d31" and "lifting" in plot.axis_kinds("linear")
    from tacit.tune import groups

    tuned = [(g.kinds, [s.name for s in g.settings]) for g in groups() if g.name == "lifting"]
    assert tuned == [(("lifting",), ["lifting.min_rise"])]
    # its settings: a section of the configuration, of the config file, of the features file
    assert list(DetectionConfig().to_dict())[-2:] == ["lifting", "truth"]
    assert DetectionConfig().lifting == LiftingConfig()
    high = DetectionConfig.from_dict({"lifting": {"min_rise": 0.3}}, "c.toml")
    assert high.lifting.min_rise == 0.3
    with pytest.raises(InputError, match="'lifting.rise' is not a setting: expected one of min_"):
        DetectionConfig.from_dict({"lifting": {"rise": 0.3}}, "c.toml")
    assert not [f for f in detect(demo, config=high) if f.kind == "lifting"]  # 20 cm < 30 cm
    # detection: one lift of 20 cm, named, ordered and nested like every kind
    everything = detect(demo)
    found = [f for f in everything if f.kind == "lifting"]
    assert len(found) == 1 and found[0].id == "lifting-1"
    assert found[0]["rise"] == pytest.approx(0.20, abs=0.01)
    assert found[0].parent is not None and found[0].parent.startswith("movement-")
    # truth by the kind's own rule, on the exact motion
    true = [f for f in truth.label(clean, config=DetectionConfig()) if f["kind"] == "lifting"]
    # the rise less the creep below v_rest at either end
    assert len(true) == 1 and true[0]["rise"] == pytest.approx(0.20, abs=0.003)
    assert abs(true[0]["t_start"] - found[0].t_start) < 0.3
    # the timeline's lane of details, tacit detect's summary line, the oracle's summary
    assert ("  lifting in", found, True) in plot.timeline_lanes(everything)
    line = next(x for x in summary(everything, prepare(demo), 0).splitlines() if "lifting-1" in x)
    assert f"rise {found[0]['rise']:.3f} m" in line and "detail of movement-" in line
    figures = approve.key_figures(found[0].to_dict())
    assert figures == f"rise {100 * found[0]['rise']:.1f} cm, score 1.00"


def test_unregistered_kind_is_gone_after_the_test():
    assert "lifting" not in registry()
    assert "lifting" not in DetectionConfig().to_dict()


def test_every_kind_owns_its_settings():
    """A kind's settings are a section of the configuration (its own, or the one it shares with
    the kind it is read off), and what the oracle and tune change are settings there."""
    config = DetectionConfig()
    sections = list(config.to_dict())
    assert sections[0] == "motion" and sections[-1] == "truth"
    for name, k in registry().items():
        if k.SETTINGS is not None:
            assert isinstance(getattr(config, k.section), k.SETTINGS), name
        for s in (*k.TUNE, *k.TOLERANCES):
            assert s.section in (k.section, "motion"), (name, s)
            assert s.key in config.to_dict()[s.section], (name, s)
