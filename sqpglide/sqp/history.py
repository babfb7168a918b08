"""Per-iteration records of the SQP and the readable iteration table."""
from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass
class IterationRecord:
    """One SQP iteration, taken at the start point x_k of the iteration."""
    iter: int
    f: float                    # objective at x_k
    cv: float                   # largest constraint/bound violation at x_k
    stationarity: float         # scaled ||grad L(x_k, lambda_QP)||_inf
    feasibility: float          # = cv
    complementarity: float      # max |lambda_i c_i|
    kkt: float                  # max of the three
    merit: float                # phi(x_k; mu_k)
    penalty: float              # mu_k
    step: float                 # accepted line-search step alpha (0 if none)
    d_norm: float               # ||d||_inf of the QP step
    active: int                 # active inequalities and bounds (nonzero multipliers)
    damping: float              # Powell theta of the BFGS update after this step (1 = undamped)
    qp_status: str
    qp_backend: str
    qp_time: float              # seconds, all attempts of this iteration's QP
    qp_iterations: int | None
    qp_residual: float          # largest scaled residual of our own check of the QP answer
    ls_evals: int               # merit evaluations in the line search
    soc: bool                   # second-order correction taken
    elastic: bool               # elastic (relaxed) QP used
    nfev: int                   # objective evaluations so far
    hessian: str = "bfgs"       # the quasi-Newton approximation in use (options["hessian"])
    soc_rounds: int = 0         # second-order correction QPs solved in the line search
    convexification: str = "none"   # the QP Hessian: "none", "augmented", "projected", "eigen", "shift"
    rho_augmented: float = 0.0  # rho of the augmented QP Hessian
    reseeded: bool = False      # the Hessian was seeded again after this step (hessian_reseed)
    hessian_shift: float = 0.0  # delta of the QP's exact Hessian + delta I (0: not shifted)

    def to_dict(self) -> dict:
        return asdict(self)


HEADER = (f"{'it':>4s} {'f':>14s} {'cv':>9s} {'stat':>9s} {'compl':>9s} {'step':>8s} "
          f"{'merit':>14s} {'mu':>9s} {'|d|':>9s} {'act':>4s} {'theta':>6s} {'qp':>18s}")


def format_record(r: IterationRecord) -> str:
    flags = ("S" if r.soc else "") + ("E" if r.elastic else "")
    return (f"{r.iter:4d} {r.f:14.7e} {r.cv:9.2e} {r.stationarity:9.2e} {r.complementarity:9.2e} "
            f"{r.step:8.2e} {r.merit:14.7e} {r.penalty:9.2e} {r.d_norm:9.2e} {r.active:4d} "
            f"{r.damping:6.3f} {(r.qp_backend + ':' + r.qp_status)[:16]:>16s}{flags:>2s}")
