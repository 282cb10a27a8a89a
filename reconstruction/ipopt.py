"""IPOPT's side of the reconstruction NLP: its options and the iteration hook that shows
progress."""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca

if TYPE_CHECKING:
    from tacit.reconstruction.problem import OptimizerOptions


class IterationCallback(ca.Callback):
    """IPOPT iteration hook that advances a tqdm bar (``bar`` set by ``solve``)."""

    def __init__(self, nx: int, ng: int, n_p: int):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.n_p = nx, ng, n_p
        self.bar = None
        self.construct("iterations", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        if name == "lam_p":
            return ca.Sparsity.dense(self.n_p)
        return ca.Sparsity(0, 0)

    def eval(self, arg):  # noqa: D401 - casadi's signature
        if self.bar is not None:
            self.bar.update(1)
        return [0]


def ipopt_options(options: OptimizerOptions) -> dict:
    ipopt = {
        "max_iter": int(options.max_iter),
        "tol": float(options.tol),
        "acceptable_tol": 1e-4,
        "acceptable_iter": 10,
        # the warm start is close: start the slacks (at zero) and the joints (maybe at a limit)
        # only 1e-4 inside their bounds, not IPOPT's default 1e-2 that would cost the penalty
        "bound_push": 1e-4,
        "bound_frac": 1e-4,
        "mu_strategy": "adaptive",
        "print_level": 5 if options.verbose else 0,
        "sb": "yes",
    }
    if options.warm_start:  # a previous solution and its multipliers, taken as they are
        ipopt.update(
            warm_start_init_point="yes",
            # 1e-6 inside the bounds: closer (1e-9) and the fraction-to-boundary rule cuts the
            # first steps to 1e-5 of a full one (carry_glass, a waypoint moved 2 cm: 28
            # iterations against 20)
            warm_start_bound_push=1e-6,
            warm_start_bound_frac=1e-6,
            warm_start_slack_bound_push=1e-6,
            warm_start_slack_bound_frac=1e-6,
            warm_start_mult_bound_push=1e-6,
            mu_strategy="monotone",  # the adaptive rule forgets the small start
            mu_init=1e-5,
        )
    return {"ipopt": ipopt, "print_time": bool(options.verbose), "expand": True}
