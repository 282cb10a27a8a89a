"""Joint trajectory CSV (docs/formats.md, "Joint trajectory CSV"): header
``t,<joint names in model order>``, seconds and radians (metres for prismatic joints), one row
per sample, written atomically.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError
from tacit.core.fileio import atomic_open


def write_joint_csv(
    path: str | os.PathLike, t: np.ndarray, q: np.ndarray, joint_names: list[str]
) -> None:
    """Write times ``t`` (N,) [s] and joint positions ``q`` (N, nq) [rad] under ``joint_names``."""
    t = np.asarray(t, dtype=float).reshape(-1)
    q = np.asarray(q, dtype=float)
    names = list(joint_names)
    if q.ndim != 2 or q.shape != (len(t), len(names)):
        raise ValueError(f"expected q of shape ({len(t)}, {len(names)}), got {q.shape}")
    if not np.all(np.isfinite(q)) or not np.all(np.isfinite(t)):
        raise ValueError("joint trajectory has non-finite values")
    with atomic_open(path, "w", encoding="utf-8", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t", *names])
        for ti, qi in zip(t, q, strict=True):
            writer.writerow([f"{ti:.6f}", *(f"{v:.10f}" for v in qi)])


def read_joint_csv(
    path: str | os.PathLike, joint_names: list[str] | None = None
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Read a joint CSV: ``(t (N,) [s], q (N, nq) [rad], joint names)``.

    With ``joint_names`` the columns must be exactly those joints (any order; ``q`` comes back
    in the given order). Errors name the file, line (header = 1) and column.
    """
    path = Path(path)
    try:
        with open(path, encoding="utf-8", newline="") as handle:
            rows = list(csv.reader(handle))
    except FileNotFoundError as err:
        raise InputError("file not found", str(path)) from err
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read file ({err})", str(path)) from err
    if not rows or not rows[0] or rows[0][0].strip() != "t":
        raise InputError("expected a header row 't,<joint names>'", f"{path}:1")
    header = [h.strip() for h in rows[0]]
    names = header[1:]
    if joint_names is not None:
        missing = [n for n in joint_names if n not in names]
        extra = [n for n in names if n not in joint_names]
        if missing or extra:
            raise InputError(
                f"expected joint columns {', '.join(joint_names)}; "
                f"missing {missing or 'none'}, unexpected {extra or 'none'}",
                f"{path}:1",
            )
    data, lines = [], []
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise InputError(f"expected {len(header)} columns, got {len(row)}", f"{path}:{line}")
        values = []
        for col, cell in enumerate(row, start=1):
            try:
                value = float(cell)
            except ValueError:
                value = float("nan")
            if not np.isfinite(value):
                raise InputError(
                    f"column '{header[col - 1]}': expected a number, got {cell!r}",
                    f"{path}:{line}:{col}",
                )
            values.append(value)
        data.append(values)
        lines.append(line)
    if len(data) < 1:
        raise InputError("no data rows", str(path))
    array = np.asarray(data)
    t, q = array[:, 0], array[:, 1:]
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if len(bad):
        raise InputError(
            f"column 't': expected strictly increasing times, got {t[bad[0] + 1]:g} after "
            f"{t[bad[0]]:g}",
            f"{path}:{lines[bad[0] + 1]}",
        )
    if joint_names is not None:
        q = q[:, [names.index(n) for n in joint_names]]
        names = list(joint_names)
    return t, q, names
