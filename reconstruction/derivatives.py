"""The derivatives IPOPT asks for, built on one knot where the problem repeats itself.

With lifted poses (``OptimizerOptions.poses`` ``lifted``) the NLP holds, for every knot ``k``,
twelve hard rows ``pose_k - kin(q_k, base)``: the object's lifted pose against the arm's
kinematics at that knot. They are the same function at every knot, and they are most of what
CasADi differentiates: the Jacobian of the rows and the Hessian of the Lagrangian it generates
over the whole expanded graph spent most of the solver's build on these rows (carry_glass:
about 1.5 s of 2.6 s). The joint-effort rows (``reconstruction.effort``) are another such
function: one knot's inverse dynamics of its joints and of its velocities and accelerations,
which are affine in the joints of its neighbours (:class:`MappedRows`).

Here each such function is differentiated once, on one knot: the pose rows' Jacobian (12 x (nq
+ nb)) and the Hessian of ``lam_k . kin(q, b)`` in ``(q, b)``, ``nb`` the base's decision
variables (none for a fixed base); a mapped row's in its arguments, carried to the decision
variables by the chain rule through their affine map. That function is inlined at every knot
and its entries scattered into the NLP's Jacobian and Hessian (the base's block summed over the
knots); CasADi's own differentiation is left the rest of the problem (the task's rows,
collisions, the objective). What IPOPT evaluates is one SX graph, as before, and equals
CasADi's own derivatives to rounding (``tests/test_derivatives.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class LiftedRows:
    """Where the lifted pose rows sit in the NLP, and what they are made of.

    ``row``: the first of the 12 K rows in ``g`` (3 K positions, then 9 K rotation entries, knot
    by knot); ``lifted``: the first of the 12 K lifted pose variables in ``x`` (the same order);
    ``base``: the first of the ``nb`` base variables in ``x`` (the vector's end); the joint knots
    are ``x[:nq K]``, knot by knot. ``pose``: ``(q, base_p, base_R, grasp_p, grasp_R) -> (p, R)``
    (``robots.kinematics``); ``base_symbol``, ``base_position``, ``base_rotation``: the
    placement's MX decision symbol (empty for a fixed base) and its position (3, 1) and
    rotation (3, 3) as expressions of it and of the parameters; ``grasp``: (p, R) constants."""

    row: int
    lifted: int
    base: int
    nq: int
    knots: int
    pose: ca.Function
    base_symbol: ca.MX
    base_position: ca.MX
    base_rotation: ca.MX
    grasp: tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class MappedRows:
    """Rows that are one function of a few affine arguments at each of ``n`` knots:
    ``g[row : row + m n] = vec(function.map(n)(arguments, parameters))`` (knot by knot, ``m``
    rows each). ``arguments`` (nw, n): MX expressions affine in the decision variables (their
    coefficients may be parameters), e.g. a knot's joints and its finite-difference velocities
    and accelerations; ``parameters`` (np, 1): MX of the parameters alone, the same at every
    knot; ``function``: ``(w (nw,), parameters (np,)) -> (m,)``. The joint-effort rows
    (``reconstruction.effort``) are such rows."""

    row: int
    function: ca.Function
    arguments: ca.MX
    parameters: ca.MX


def derivative_functions(
    x: ca.MX,
    p: ca.MX,
    f: ca.MX,
    g: ca.MX,
    lifted: LiftedRows | None,
    mapped: tuple[MappedRows, ...] = (),
) -> tuple[dict, dict]:
    """The NLP as one SX graph (``{"x", "p", "f", "g"}`` for ``nlpsol``) and the options that
    hand IPOPT its constraint Jacobian (``jac_g``) and the upper triangle of the Lagrangian's
    Hessian (``hess_lag``): the pose rows' part and each :class:`MappedRows`' built on one
    knot and inlined at every knot, the rest by CasADi."""
    nx, ng, n_p = int(x.numel()), int(g.numel()), int(p.numel())
    extra = [m.arguments for m in mapped] + [m.parameters for m in mapped]
    expanded = ca.Function("nlp", [x, p], [f, g, *extra]).expand()
    xs, ps = ca.SX.sym("x", nx), ca.SX.sym("p", n_p)
    fs, gs, *extra_sx = expanded(xs, ps)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", ng)

    blocks: list[tuple[int, ca.SX, ca.SX]] = []  # (first row, Jacobian rows, Hessian part)
    if lifted is not None:
        blocks.append((lifted.row, *_pose_derivatives(lifted, p, xs, ps, lam_g, nx)))
    for i, rows in enumerate(mapped):
        w, par = extra_sx[i], extra_sx[len(mapped) + i]
        blocks.append((rows.row, *_mapped_derivatives(rows, w, par, xs, lam_g)))
    blocks.sort(key=lambda b: b[0])

    taken = np.zeros(ng, bool)
    for first, jac_rows, _ in blocks:
        taken[first : first + jac_rows.shape[0]] = True
    rest = np.flatnonzero(~taken)  # every row the blocks do not own
    g_rest = gs[rest.tolist()]
    jac_rest = ca.jacobian(g_rest, xs)
    lagrangian = lam_f * fs + ca.dot(lam_g[rest.tolist()], g_rest)
    hess = ca.triu(ca.hessian(lagrangian, xs)[0])

    pieces, done, at = [], 0, 0  # the Jacobian's rows in order: the rest's between the blocks
    for first, jac_rows, hess_part in blocks:
        pieces.append(jac_rest[at : at + first - done, :])
        at += first - done
        pieces.append(jac_rows)
        done = first + jac_rows.shape[0]
        union = hess.sparsity() + hess_part.sparsity()
        hess = ca.project(hess, union) + ca.project(hess_part, union)
    pieces.append(jac_rest[at:, :])
    jac = ca.vertcat(*pieces)

    nlp = {"x": xs, "p": ps, "f": fs, "g": gs}
    options = {
        "jac_g": ca.Function("nlp_jac_g", [xs, ps], [gs, jac], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function(
            "nlp_hess_l",
            [xs, ps, lam_f, lam_g],
            [hess],
            ["x", "p", "lam_f", "lam_g"],
            ["triu_hess_gamma_x_x"],
        ),
    }
    return nlp, options


def _pose_derivatives(
    lifted: LiftedRows, p: ca.MX, xs: ca.SX, ps: ca.SX, lam_g: ca.SX, nx: int
) -> tuple[ca.SX, ca.SX]:
    """The pose rows' Jacobian (12 K x nx) and their part of the Hessian (upper triangle)."""
    nq, k_count = lifted.nq, lifted.knots
    r0, r1 = lifted.row, lifted.row + 12 * k_count
    nb = int(lifted.base_symbol.numel())
    knot, jac_sp, hess_sp, used = _knot_function(lifted, p)
    q = ca.reshape(xs[: nq * k_count], nq, k_count)
    b = xs[lifted.base : lifted.base + nb]
    lam = ca.vertcat(
        ca.reshape(lam_g[r0 : r0 + 3 * k_count], 3, k_count),
        ca.reshape(lam_g[r0 + 3 * k_count : r1], 9, k_count),
    )
    jac_values, hess_values = knot.map(k_count)(q, b, ps[used], lam)
    return (
        _pose_jacobian(lifted, jac_sp, jac_values, nx),
        _pose_hessian(lifted, hess_sp, hess_values, nx),
    )


def _mapped_derivatives(
    rows: MappedRows, w: ca.SX, par: ca.SX, xs: ca.SX, lam_g: ca.SX
) -> tuple[ca.SX, ca.SX]:
    """Jacobian rows (m n x nx) and Hessian part (upper triangle) of :class:`MappedRows`, by
    the chain rule through the affine arguments: ``J = blockdiag(J_w) A`` and ``H = A^T
    blockdiag(H_w) A``, where ``A`` is the arguments' Jacobian in the decision variables
    (constant in them; its entries may be parameters) and ``J_w``, ``H_w`` one knot's
    derivatives in its arguments, inlined at every knot."""
    fn = rows.function
    nw, n = w.shape
    m = int(fn.size1_out(0))
    w1, p1, mu = ca.SX.sym("w", nw), ca.SX.sym("p", par.numel()), ca.SX.sym("mu", m)
    out = fn(w1, p1)
    jac_w = ca.jacobian(out, w1)
    hess_w = ca.hessian(ca.dot(mu, out), w1)[0]  # whole: the chain rule needs both triangles
    knot = ca.Function("mapped_knot", [w1, p1, mu], [jac_w.nz[:], hess_w.nz[:]])
    mus = ca.reshape(lam_g[rows.row : rows.row + m * n], m, n)
    jac_values, hess_values = knot.map(n)(w, par, mus)
    a = ca.jacobian(ca.vec(w), xs)  # (nw n, nx): affine arguments, so free of x
    if ca.depends_on(a, xs):
        raise ValueError("mapped rows: an argument is not affine in the decision variables")
    jac_blocks = ca.diagcat(*[ca.SX(jac_w.sparsity(), jac_values[:, k]) for k in range(n)])
    hess_blocks = ca.diagcat(*[ca.SX(hess_w.sparsity(), hess_values[:, k]) for k in range(n)])
    return ca.mtimes(jac_blocks, a), ca.triu(ca.mtimes(a.T, ca.mtimes(hess_blocks, a)))


def _knot_function(
    lifted: LiftedRows, p: ca.MX
) -> tuple[ca.Function, ca.Sparsity, ca.Sparsity, list[int]]:
    """One knot's pose rows differentiated: ``(q, b, p_used, lam (12,)) -> (J nonzeros,
    triu H nonzeros)`` of ``kin(q, base(b, p))`` in ``z = (q, b)``, with the sparsities and
    the parameters the base depends on (``used``, indices into ``p``)."""
    nq, nb, n_p = lifted.nq, int(lifted.base_symbol.numel()), int(p.numel())
    q1, b1 = ca.SX.sym("q", nq), ca.SX.sym("b", nb)
    p1, l1 = ca.SX.sym("p", n_p), ca.SX.sym("lam", 12)
    # the base's pose as a function of its variables and the parameters, made from the
    # placement's own expressions (a fixed base: two parameters; a chosen one: x, y, z, yaw)
    base = ca.Function(
        "base", [lifted.base_symbol, p], [lifted.base_position, lifted.base_rotation]
    ).expand()
    bp, br = base(b1, p1)
    gp, gr = (ca.DM(np.asarray(v, float)) for v in lifted.grasp)
    pos, rot = lifted.pose(q1, bp, br, gp, gr)
    e = ca.vertcat(pos, ca.vec(rot))
    z = ca.vertcat(q1, b1)
    jac = ca.jacobian(e, z)
    hess = ca.triu(ca.hessian(ca.dot(l1, e), z)[0])
    full = ca.Function("knot", [q1, b1, p1, l1], [jac.nz[:], hess.nz[:]])
    # only the parameters the base reads go in: each knot's copy is then small
    used = sorted(set(ca.jacobian_sparsity(ca.vertcat(bp, ca.vec(br)), p1).get_col()))
    p_used = ca.SX.sym("p_used", len(used))
    p_full = ca.SX.zeros(n_p, 1)
    for j, i in enumerate(used):
        p_full[i] = p_used[j]
    knot = ca.Function("pose_rows_knot", [q1, b1, p_used, l1], full(q1, b1, p_full, l1))
    return knot, jac.sparsity(), hess.sparsity(), used


def _pose_jacobian(lifted: LiftedRows, sp: ca.Sparsity, values: ca.SX, nx: int) -> ca.SX:
    """The pose rows' Jacobian (12 K x nx): +1 on the lifted pose, minus the kinematics'."""
    nq, k_count = lifted.nq, lifted.knots
    r, c = (np.asarray(v) for v in sp.get_triplet())
    k = np.repeat(np.arange(k_count), len(r))
    r, c = np.tile(r, k_count), np.tile(c, k_count)
    rows = np.where(r < 3, 3 * k + r, 3 * k_count + 9 * k + (r - 3))
    cols = np.where(c < nq, nq * k + c, lifted.base + (c - nq))
    knots = np.arange(k_count)[:, None]
    one_rows = np.concatenate(
        [(3 * knots + np.arange(3)).ravel(), (3 * k_count + 9 * knots + np.arange(9)).ravel()]
    )
    one_cols = lifted.lifted + one_rows
    rows = np.concatenate([rows, one_rows])
    cols = np.concatenate([cols, one_cols])
    nz = ca.vertcat(-ca.vec(values), ca.DM.ones(len(one_rows)))
    return _from_triplets(rows, cols, nz, 12 * k_count, nx)


def _pose_hessian(lifted: LiftedRows, sp: ca.Sparsity, values: ca.SX, nx: int) -> ca.SX:
    """The pose rows' part of the Lagrangian's Hessian (upper triangle, nx x nx): minus each
    knot's kinematics weighted by its rows' multipliers; the base's block summed over knots."""
    nq, k_count = lifted.nq, lifted.knots
    r, c = (np.asarray(v) for v in sp.get_triplet())
    on_q = c < nq  # (r <= c: both joints); else a joint-base or base-base entry
    base_base = r >= nq
    rows, cols, parts = [], [], []
    for where, sum_knots in ((~base_base, False), (base_base, True)):
        idx = np.flatnonzero(where)
        if idx.size == 0:
            continue
        block = values[idx.tolist(), :]
        if sum_knots:
            rows.append(lifted.base + r[idx] - nq)
            cols.append(lifted.base + c[idx] - nq)
            parts.append(ca.sum2(block))
            continue
        k = np.repeat(np.arange(k_count), idx.size)
        rr, cc = np.tile(r[idx], k_count), np.tile(c[idx], k_count)
        rows.append(nq * k + rr)
        cols.append(np.where(np.tile(on_q[idx], k_count), nq * k + cc, lifted.base + cc - nq))
        parts.append(ca.vec(block))
    return _from_triplets(np.concatenate(rows), np.concatenate(cols), -ca.vertcat(*parts), nx, nx)


def _from_triplets(rows: np.ndarray, cols: np.ndarray, nz: ca.SX, n: int, m: int) -> ca.SX:
    """A sparse SX matrix from distinct (row, column, value) entries."""
    order = np.lexsort((rows, cols))  # column-major, as CasADi stores nonzeros
    sp = ca.Sparsity.triplet(n, m, rows[order].tolist(), cols[order].tolist())
    if sp.nnz() != len(order):
        raise ValueError("repeated entries in a derivative's triplets")
    return ca.SX(sp, nz[order.tolist()])
