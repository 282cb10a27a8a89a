"""Re-solve after an edit: the previous solution and its multipliers as IPOPT's starting point.

``tacit reconstruct`` writes ``solver_state.npz`` beside ``optimized.csv``: the decision vector
``x`` (nx,) of the optimised replay, IPOPT's bound multipliers ``lam_x`` (nx,) and row
multipliers ``lam_g`` (ng,), and ``structure``, the digest of what fixes the NLP's structure
(``Problem.structure``: the arm, the knot count, each constraint's layout, the solver settings).
``--warm-start DIR`` reads it back; when the new problem has the same structure (a waypoint
moved, a tolerance changed: every number is a parameter) the solve starts from that point with
those multipliers (IPOPT's ``warm_start_init_point``), a few iterations from the new solution.
Otherwise the state does not apply and the usual warm start is used, with a one-line note.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError
from tacit.core.fileio import atomic_open

STATE_FILE = "solver_state.npz"


@dataclass(frozen=True, eq=False)
class SolverState:
    """A solution ``x`` (nx,) with its multipliers ``lam_x`` (nx,), ``lam_g`` (ng,), and the
    ``structure`` digest of the problem it solved."""

    structure: str
    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray

    def start(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x, lam_x, lam_g)``, as ``reconstruction.solve.solve`` takes them."""
        return self.x, self.lam_x, self.lam_g


def write_state(path: str | os.PathLike, structure: str, result) -> None:
    """``solver_state.npz`` of ``result`` (a ``reconstruction.solve.Result``), atomically."""
    buffer = io.BytesIO()
    np.savez(
        buffer,
        structure=np.array(structure),
        x=np.asarray(result.x, float),
        lam_x=np.asarray(result.lam_x, float),
        lam_g=np.asarray(result.lam_g, float),
    )
    with atomic_open(path, "wb") as f:
        f.write(buffer.getvalue())


def read_state(folder: str | os.PathLike, where: str = "--warm-start") -> SolverState:
    """The solver state in ``folder`` (a previous ``tacit reconstruct --out``); ``InputError``
    naming ``where`` when it is missing or unreadable."""
    path = Path(folder) / STATE_FILE
    if not path.is_file():
        raise InputError(
            f"no {STATE_FILE} in {folder} (tacit reconstruct writes it into its --out folder)",
            where,
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            state = SolverState(
                str(data["structure"]),
                np.asarray(data["x"], float).reshape(-1),
                np.asarray(data["lam_x"], float).reshape(-1),
                np.asarray(data["lam_g"], float).reshape(-1),
            )
    except (OSError, ValueError, KeyError) as err:
        raise InputError(f"{path} is not a solver state ({err})", where) from err
    if len(state.x) != len(state.lam_x) or not np.all(np.isfinite(state.x)):
        raise InputError(f"{path} is damaged: its solution and multipliers disagree", where)
    return state


def applies(state: SolverState, problem) -> str | None:
    """Why ``state`` cannot warm-start ``problem`` (a ``reconstruction.problem.Problem``), or
    None when it can."""
    if state.structure != problem.structure:
        return "the problem's structure changed (knots, constraints or solver settings)"
    if len(state.x) != len(problem.x_lb) or len(state.lam_g) != len(problem.g_lb):
        return "its sizes differ from the problem's"
    if not problem.options.warm_start:
        return "the solver was not built for a warm start"
    return None
