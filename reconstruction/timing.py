"""Where a command's wall time went: named parts timed in order, and the one line that says so.

``tacit reconstruct`` (and ``tacit demo``, through it) ends with that line, e.g.
``wall time 3.1 s: start 1.2 s, build 0.9 s (disk cache), solve 0.6 s, ...``: ``start`` is the
process's own start and imports (from the operating system's record of when the process began,
Linux ``/proc``; absent elsewhere), the rest the parts of the run, and ``other`` what no part
covers (reading the inputs, the table).
"""

from __future__ import annotations

import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

_inside = [0]  # verbs run inside another (tacit demo's steps): the process is not theirs


@contextmanager
def inside_another_verb():
    """While a verb runs as a step of another (``tacit demo``), its line leaves out the
    process's start, which belongs to the outer verb."""
    _inside[0] += 1
    try:
        yield
    finally:
        _inside[0] -= 1


def process_age() -> float | None:
    """Seconds since this process started [s] (Linux ``/proc``), or None where unknown or
    inside another verb (:func:`inside_another_verb`)."""
    if _inside[0]:
        return None
    try:
        with open("/proc/self/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        with open("/proc/uptime", encoding="ascii") as f:
            uptime = float(f.read().split()[0])
        started = int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22: starttime [ticks]
    except (OSError, ValueError, IndexError):
        return None
    return max(uptime - started, 0.0)


@dataclass
class Stopwatch:
    """Wall time [s] per named part, in the order first timed (a part timed twice adds up);
    ``notes`` carry a word per part (how the solver was obtained: built, or from which cache)."""

    parts: dict[str, float] = field(default_factory=dict)
    notes: dict[str, str] = field(default_factory=dict)

    @contextmanager
    def part(self, name: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - start)

    def add(self, name: str, seconds: float) -> None:
        self.parts[name] = self.parts.get(name, 0.0) + float(seconds)

    def merge(self, other: Stopwatch) -> None:
        for name, seconds in other.parts.items():
            self.add(name, seconds)
        self.notes.update(other.notes)

    def line(self, total: float | None = None, start: float | None = None) -> str:
        """``wall time T s: part t s (note), ...``: ``total`` [s] the whole wall time (default
        the parts' sum; ``other`` is what the parts leave of it), ``start`` [s] the process's
        start and imports, counted in ``total``."""
        parts = dict(self.parts)
        if start is not None:
            parts = {"start": start, **parts}
        covered = sum(parts.values())
        total = covered if total is None else max(float(total), covered)
        if total - covered >= 0.005:
            parts["other"] = total - covered
        text = ", ".join(
            f"{name} {seconds:.2f} s" + (f" ({self.notes[name]})" if name in self.notes else "")
            for name, seconds in parts.items()
        )
        return f"wall time {total:.2f} s: {text}"
