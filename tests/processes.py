"""Helpers for the tests that start tacit's commands as processes."""

from __future__ import annotations

import signal


def ctrl_c_stops() -> None:
    """``preexec_fn`` of a child that a test stops with SIGINT (``tacit view``): SIGINT's
    default disposition in the child, whatever this process has. An ignored SIGINT is
    inherited across ``exec``, and Python then raises no KeyboardInterrupt: a viewer started
    from a pytest worker that ignored it never stopped (both viewer tests timed out at 60 s in
    one full run; a viewer started with SIGINT ignored does not stop on it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
