"""One detector per feature kind (docs/formats.md); ``features.detect`` runs them all.

Each detector is a function ``detect_<kind>(signals, config, ...) -> list[Feature]`` reading the
adaptively smoothed ``Signals`` of ``features.detectors.signals``; ids are assigned afterwards.
"""
