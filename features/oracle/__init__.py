"""The oracle as a page: ``tacit approve FEATURES --web`` (``features.oracle.server``)."""
