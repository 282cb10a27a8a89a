"""Solve a built ``Problem`` with IPOPT and return a ``Result`` that checks itself.

``solve(problem, q_init)`` warm-starts IPOPT from joint positions (the cloning solution, resampled
to the knots), silences IPOPT unless ``options.verbose``, and shows the iterations as a progress
bar on stderr. The result knows whether IPOPT converged (``success``), how long it took
(``solve_time``), how many iterations it needed, the slack of every constraint and the verdict of
every constraint on the solution: the kinds' own judges (``Constraint.judge``, the ones the
independent checker runs) on the optimiser's motion at the knots.

``Result.raise_for_status()`` turns a failure into the project's errors: a constraint whose slack
stayed positive and that the judge finds missed is the user's spec asking for the impossible
(``InputError`` naming the constraint id and by how much, exit code 2); IPOPT failing otherwise is
a ``SolverError`` carrying the result. A solve that converged but that the judge finds short of a
constraint is returned as it is: ``metrics.json`` (the independent checker on Pinocchio's
kinematics, ``reconstruction.metrics``) reports it and ``tacit reconstruct`` exits 3.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace

import numpy as np

from tacit.core.errors import InputError, SolverError
from tacit.features.constraints.base import Measure
from tacit.reconstruction.problem import ConstraintVerdict, Problem

SLACK_TOLERANCE = 1e-6  # [constraint unit] a slack above this means the constraint was relaxed
ANCHOR_KINDS = frozenset({"start", "goal"})


@dataclass(frozen=True)
class Violation:
    """A measure of a relaxed constraint that the solution does not keep."""

    constraint_id: str
    kind: str
    measure: Measure
    slack: float  # [constraint unit] the constraint's slack
    scale: float = 1.0  # [constraint unit] one of its tolerances in the slack's unit

    @property
    def excess(self) -> float:
        return self.measure.excess()

    @property
    def relative_slack(self) -> float:
        """The slack in the constraint's own tolerances (``Constraint.slack_scale``)."""
        return self.slack / max(self.scale, 1e-12)

    def message(self) -> str:
        m = self.measure
        unit_text = f" {m.unit}" if m.unit not in ("", "1") else ""
        value = "not measurable" if m.value is None else f"{m.value:.4g}{unit_text}"
        return (
            f"constraint {self.constraint_id} ({self.kind}) cannot be held: {m.what} {value} "
            f"exceeds the tolerance {m.tolerance:.4g}{unit_text} by {self.excess:.4g}{unit_text}"
        )


@dataclass(frozen=True, eq=False)
class Result:
    """What IPOPT returned, judged.

    t: (K,) [s]; q: (K, nq) [rad | m] joint positions at the knots; slacks: constraint id ->
    slack; verdicts: the judge's verdict on every anchor and constraint (``problem.owners``
    order).
    """

    problem: Problem
    t: np.ndarray
    q: np.ndarray
    x: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time: float  # [s] wall time inside IPOPT
    objective: float
    slacks: dict[str, float]
    verdicts: tuple[ConstraintVerdict, ...]
    phases: int = 1  # 2: the hard solve failed and the slacks were freed; 3: hard again
    lam_x: np.ndarray | None = None  # (nx,) IPOPT's bound multipliers at the solution
    lam_g: np.ndarray | None = None  # (ng,) its row multipliers (with x: a warm start)

    @property
    def max_slack(self) -> float:
        return max(self.slacks.values(), default=0.0)

    @property
    def violations(self) -> list[Violation]:
        """Missed measures of relaxed constraints, the most relaxed first, relative to each
        constraint's tolerance (the slack over ``Constraint.slack_scale``, which the relaxed
        problem also penalises in): the constraint the penalised problem gave up on most, in
        what it allows, is the likeliest cause; those dragged along by it come after."""
        slack = self.problem.judge.slack
        scale = self.problem.slack_scale
        index = {o.id: o.slack for o in self.problem.owners}
        out = [
            Violation(v.id, v.kind, m, v.slack, float(scale[index[v.id]]))
            for v in self.verdicts
            for m in v.verdict.measures
            if not m.held(slack) and v.slack > SLACK_TOLERANCE
        ]
        return sorted(
            out,
            key=lambda v: (-v.relative_slack, -v.excess / max(v.measure.tolerance, 1e-9)),
        )

    @property
    def missed(self) -> list[str]:
        """Ids of the spec's constraints the judge finds missed on the solution (anchors not
        counted)."""
        slack = self.problem.judge.slack
        ids = {c.id for c in self.problem.spec.constraints}
        return [v.id for v in self.verdicts if v.id in ids and not v.verdict.held(slack)]

    @property
    def held(self) -> bool:
        """Every constraint and anchor held by the judge (at the knots)."""
        slack = self.problem.judge.slack
        return all(v.verdict.held(slack) for v in self.verdicts)

    def raise_for_status(self) -> Result:
        """``InputError`` for a spec that cannot be held, ``SolverError`` for a solver failure."""
        violations = self.violations
        if violations:
            text = violations[0].message()
            if len(violations) > 1:
                others = sorted({v.constraint_id for v in violations[1:]})
                others = [o for o in others if o != violations[0].constraint_id]
                if others:
                    text += f" (also cannot be held: {', '.join(others)})"
            raise InputError(text, self.problem.source)
        if not self.success:
            raise SolverError(
                f"IPOPT failed ({self.status}) after {self.iterations} iterations "
                f"on {self.problem.knots} knots",
                self,
            )
        return self


def solve(
    problem: Problem,
    q_init: np.ndarray,
    show_progress: bool = True,
    start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Result:
    """Solve ``problem`` from joint positions ``q_init`` (K, nq); never raises on non-convergence
    (call ``Result.raise_for_status``). ``start``: a previous solution ``(x, lam_x, lam_g)`` of
    the same structure (``reconstruction.resume``), IPOPT's starting point and multipliers
    instead (for a problem built with ``OptimizerOptions.warm_start``).

    Up to three phases. First the slacks are fixed at zero: every task constraint is hard (at
    its margin), so the solution holds it however the smoothness would trade against an L1
    penalty. Only if that fails (IPOPT finds no such point from the warm start) are the slacks
    freed up to ``problem.slack_max`` and the problem solved again from the same warm start.
    Where that relaxed solution still misses constraints, the hard problem is solved once more
    from it: a point that nearly holds every constraint is a better start than the inverse
    kinematics was, and a hard solve that now converges holds them all (``phases`` 3); not when
    only the ends are missed and a solve with their position only follows
    (``OptimizerOptions.ends_fallback``). Where it does not, the relaxed solution is the
    answer: the constraints whose errors exceed their tolerances are the ones that cannot be
    held.
    """
    x0 = problem.initial_guess(q_init) if start is None else np.asarray(start[0], float)
    lam = None if start is None else (start[1], start[2])
    first = _run(problem, x0, problem.x_lb, problem.x_ub, show_progress, "optimising", lam)
    if first.success:  # every row held at its aim: relaxing cannot do better
        return first
    x_lb, x_ub = problem.relaxed_bounds()
    second = _run(problem, x0, x_lb, x_ub, show_progress, "diagnosing", lam)
    runs, missed = [first, second], second.violations
    ends_only = {v.kind for v in missed} <= ANCHOR_KINDS
    if second.success and missed and not (problem.options.ends_fallback and ends_only):
        third = _run(problem, second.x, problem.x_lb, problem.x_ub, show_progress, "retrying")
        runs.append(third)
        if third.success:
            return _phases(third, runs)
    return _phases(second, runs)


def _phases(answer: Result, runs: list[Result]) -> Result:
    """``answer`` with the time and iterations of every run, and their number as ``phases``."""
    return replace(
        answer,
        solve_time=sum(r.solve_time for r in runs),
        iterations=sum(r.iterations for r in runs),
        phases=len(runs),
    )


def _run(
    problem: Problem,
    x0: np.ndarray,
    x_lb: np.ndarray,
    x_ub: np.ndarray,
    show_progress: bool,
    what: str,
    lam: tuple[np.ndarray, np.ndarray] | None = None,
) -> Result:
    callback = problem.callback
    bar = None
    if callback is not None and show_progress and not os.environ.get("TACIT_QUIET"):
        from tqdm import tqdm

        bar = tqdm(
            total=problem.options.max_iter,
            desc=f"{what} {problem.knots} knots",
            unit="it",
            leave=False,
            dynamic_ncols=True,
            disable=None,  # only on a terminal, never flooding logs
        )
        callback.bar = bar
    warm = {} if lam is None else {"lam_x0": lam[0], "lam_g0": lam[1]}
    start = time.perf_counter()
    try:
        out = problem.solver(
            x0=np.clip(x0, x_lb, x_ub), p=problem.p, lbx=x_lb, ubx=x_ub, lbg=problem.g_lb,
            ubg=problem.g_ub, **warm,
        )  # fmt: skip
    except RuntimeError as err:
        raise SolverError(f"IPOPT raised: {err}") from err
    finally:
        elapsed = time.perf_counter() - start
        if bar is not None:
            bar.close()
            callback.bar = None
    stats = problem.solver.stats()
    x = np.asarray(out["x"], dtype=float).reshape(-1)
    slack = problem.slacks(x)
    slacks: dict[str, float] = {}
    for owner in problem.owners:
        slacks[owner.id] = max(slacks.get(owner.id, 0.0), float(slack[owner.slack]))
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level"
    return Result(
        problem=problem,
        t=problem.t.copy(),
        q=problem.joint_positions(x),
        x=x,
        success=success,
        status=status,
        iterations=int(stats.get("iter_count", -1)),
        solve_time=float(elapsed),
        objective=float(out["f"]),
        slacks=slacks,
        verdicts=problem.verdicts(x),
        lam_x=np.asarray(out["lam_x"], float).reshape(-1),
        lam_g=np.asarray(out["lam_g"], float).reshape(-1),
    )
