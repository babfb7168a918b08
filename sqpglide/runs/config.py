"""The configuration of a reproduction: read once from the arguments, validated, then read by
every runner, the store (as the runs' inputs) and the writers.

:class:`RunConfig` is the one owner of every run option: each field that a user can set is
declared with its default, its help text, its choices (imported from the module that defines
them) and its lower bound.  The command line of ``sqpglide reproduce`` is built from these
declarations (:func:`add_arguments`), and a sweep spec's ``[settings]`` take exactly the fields
marked for sweeps (:data:`SWEEP_SETTINGS`), checked by the same :meth:`RunConfig.validate`.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

from ..collocation.scp_sparse import SCPOptions
from ..cvp.options import CVP_HESSIANS, CVPOptions
from ..errors import InputError
from ..qp.backends import available as qp_backends
from ..qp.backends import check_backend
from ..sugv.range_problem import SUGV_CVP

#: every run name in order; ``guidance`` last
RUN_NAMES = ("max_de", "uniform_N10", "uniform_N15", "uniform_N20", "nonuniform_N10", "nonuniform_N15",
             "nonuniform_N20", "nonuniform_N20_chi400", "collocation", "ground_arc", "guidance")


def _qp_check(option: str):
    """The QP layer's own check of a backend name (:func:`sqpglide.qp.backends.check_backend`:
    a qpsolvers backend, ``cvxpy`` or ``cvxpy:SOLVER``) as an InputError naming ``option``."""
    def check(value) -> None:
        try:
            check_backend(value)
        except ValueError as exc:
            raise InputError(f"{option}: {str(exc).removeprefix('qp_solver: ')}") from None
    return check


#: the named initial controls of the CVP runs (``start``); anything else is a file
STARTS = ("default", "max_de")


def setting(default, help: str, *, choices=None, minimum: int | None = None, sweep: bool = True, type=str,
            check=None):
    """A run option: its default, its help text, its choices (a tuple, or a callable giving the
    installed ones), the least integer it may be, whether a sweep spec may set it, and a check of
    its own (``check(value)`` raising InputError)."""
    return field(default=default, metadata={"help": help, "choices": choices, "minimum": minimum,
                                            "sweep": sweep, "type": type, "check": check})


def _check_wind(value) -> None:
    from ..sugv.wind import parse_wind
    if value is not None:
        parse_wind(value)


def _check_start(value) -> None:
    from pathlib import Path
    if not isinstance(value, str) or not (value in STARTS or Path(value).is_file()):
        raise InputError(f"--start: {value!r} is neither {' nor '.join(STARTS)} nor a file")


@dataclass(frozen=True)
class RunConfig:
    """What to run and with which settings (the ``--`` options of ``sqpglide reproduce``)."""
    names: tuple = RUN_NAMES
    airframe: str = setting("reference", "shipped airframe name or TOML file", sweep=False)
    scenario: str = setting("thesis", "shipped scenario name or TOML file", sweep=False)
    nlp_solver: str = setting(CVPOptions.default("nlp_solver"), "NLP solver of the CVP runs: "
                              + CVPOptions.doc("nlp_solver"), choices=CVPOptions.choices("nlp_solver"))
    qp_solver: str = setting(CVPOptions.default("qp_solver"), "QP backend of the SQP (clarabel: see "
                             "docs/reproduction.md for why not osqp here)", choices=qp_backends,
                             check=_qp_check("--qp-solver"))
    maxiter: int = setting(600, "SQP iteration limit per run", minimum=1, type=int)
    interp: str = setting(SUGV_CVP.kind, "control interpolation of the CVP runs: "
                          + CVPOptions.doc("kind"), choices=CVPOptions.choices("kind"))
    hessian: str | None = setting(None, "Hessian of the SQP on the CVP runs (default: partitioned-sr1, "
                                  "seeded by finite differences; fd: finite differences at every point)",
                                  choices=CVP_HESSIANS)
    sensitivities: str = setting(CVPOptions.default("sensitivities"), "first derivatives of the CVP runs: "
                                 + CVPOptions.doc("sensitivities"),
                                 choices=CVPOptions.choices("sensitivities"))
    colloc_intervals: int = setting(40, "equal mesh intervals (4 LG points each) the collocation run starts "
                                    "from", minimum=1, type=int)
    colloc_refinements: int = setting(1, "error-driven hp refinements of the collocation run", minimum=0,
                                      type=int)
    colloc_splits: int = setting(8, "rounds of check points and splits where the dense re-simulation "
                                 "violates a bound, at most (the run stops at the first that passes; the "
                                 "interior point's result needs five, docs/ocp.md)", minimum=0, type=int)
    colloc_qp: str = setting("piqp", "QP backend of the collocation run's SCP: a qpsolvers backend "
                             "(piqp takes the trust box natively; clarabel is about three times slower, "
                             "see docs/measurements.md), cvxpy or cvxpy:SOLVER (the subproblems stated "
                             f"in cvxpy; the SCP's own default is {SCPOptions.default('qp_solver')})",
                             choices=qp_backends, check=_qp_check("--colloc-qp"))
    start: str = setting("default", "initial control of the CVP runs: default (δe = 4° at every node), "
                         "max_de (the upper bound at every node), or a JSON file with the nodal values "
                         "'de_nodes_deg' (a run record of OUT/runs, or its results)", check=_check_start)
    seed: int | None = setting(None, "draw the CVP runs' initial control instead: a level uniform on the "
                               "elevator's box plus at each node an independent perturbation uniform on "
                               "+-0.5 deg, clipped (numpy.random.default_rng(seed))", minimum=0, type=int)
    wind: str | None = setting(None, "the air mass of every run: a number, a constant horizontal wind in m/s "
                               "(positive: a tailwind), or a TOML file of [[wind]] component tables "
                               "(docs/wind.md); the range problem then maximizes R_h (default: the "
                               "scenario's air mass, still air for the shipped one)", check=_check_wind)
    objective: str | None = setting(None, "the range the CVP and collocation runs maximize: R_g (aleph, the "
                                    "thesis') or R_h (the ground-relative horizontal range); default R_g "
                                    "in still air, R_h in wind", choices=("R_g", "R_h"))
    figures: bool = True
    quiet: bool = False
    jobs: int | None = setting(None, "runs at a time, each in its own worker process (default: one per "
                               "core, at most one per run; 1 runs them one after the other in this "
                               "process). The results do not depend on it; the recorded wall times of "
                               "runs that shared the machine do", minimum=1, sweep=False, type=int)
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_args(cls, args) -> "RunConfig":
        """Validate the arguments of ``sqpglide reproduce`` (one-line InputError naming the option)."""
        only = getattr(args, "only", None)
        names = list(RUN_NAMES) if not only else [n.strip() for n in only.split(",") if n.strip()]
        unknown = [n for n in names if n not in RUN_NAMES]
        if unknown or not names:
            raise InputError(f"--only: unknown run name(s) {', '.join(unknown) or '(none given)'} "
                             f"(choose from {', '.join(RUN_NAMES)})")
        given = {f.name: getattr(args, f.name) for f in SETTINGS if hasattr(args, f.name)}
        cfg = cls(names=tuple(n for n in RUN_NAMES if n in names), figures=not args.no_figures,
                  quiet=args.quiet, **given)
        cfg.validate()
        return cfg

    def validate(self) -> None:
        """Every setting against its declaration; an InputError names the option."""
        for f in SETTINGS:
            check_setting(f, getattr(self, f.name))

    def solver_inputs(self, name: str) -> dict:
        """The settings that decide the result of run ``name`` (part of its record's inputs)."""
        if name in ("max_de", "guidance"):
            return {}
        chosen = {} if self.objective is None else {"objective": self.objective}
        if name in ("collocation", "ground_arc"):
            return {"colloc_intervals": self.colloc_intervals,
                    "colloc_refinements": self.colloc_refinements, "colloc_splits": self.colloc_splits,
                    "colloc_qp": self.colloc_qp, **chosen}
        out = {"nlp_solver": self.nlp_solver, "qp_solver": self.qp_solver, "maxiter": self.maxiter,
               "interp": self.interp, "hessian": self.hessian}
        if self.sensitivities != "fd":      # the default is left out: older records stay valid
            out["sensitivities"] = self.sensitivities
        out.update(chosen)
        if self.start != "default":         # the default start is left out: older records stay valid
            out["start"] = self.start
        if self.seed is not None:
            out["seed"] = self.seed
        return out

    def to_dict(self) -> dict:
        return asdict(self)

    def scenario_of(self):
        """The scenario of the runs: ``scenario`` with ``wind`` over its air mass when given."""
        from ..sugv.vehicle import get_scenario
        from ..sugv.wind import parse_wind
        sc = get_scenario(self.scenario)
        return sc if self.wind is None else sc.with_(wind=parse_wind(self.wind))


#: the declared options, in order
SETTINGS = tuple(f for f in fields(RunConfig) if "help" in f.metadata)
#: the options a sweep spec's ``[settings]`` may set
SWEEP_SETTINGS = tuple(f.name for f in SETTINGS if f.metadata["sweep"])


def flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def choices_of(f) -> tuple | None:
    c = f.metadata["choices"]
    return c() if callable(c) else c


def setting_choices(name: str) -> tuple | None:
    """The choices of the option ``name`` (the installed ones for the QP backends), or None."""
    return choices_of(next(f for f in SETTINGS if f.name == name))


def check_setting(f, value) -> None:
    """One setting against its declaration (type, lower bound, choices)."""
    meta, opt = f.metadata, flag(f.name)
    if value is None and f.default is None:
        return
    if meta["check"] is not None:
        meta["check"](value)
        return
    if meta["type"] is int:
        lo = meta["minimum"]
        if isinstance(value, bool) or not isinstance(value, int) or (lo is not None and value < lo):
            raise InputError(f"{opt}: must be an integer of at least {lo}, got {value!r}")
        return
    choices = choices_of(f)
    if choices is not None and value not in choices:
        raise InputError(f"{opt}: {value!r} is not available (choose from {', '.join(choices)})")


def add_arguments(parser) -> None:
    """The declared options as ``--`` arguments of ``parser`` (their defaults, their help)."""
    for f in SETTINGS:
        meta = f.metadata
        default = "" if f.default is None else f" (default: {f.default})"
        static = meta["choices"] if isinstance(meta["choices"], tuple) else None
        metavar = "{" + ",".join(static) + "}" if static else None
        parser.add_argument(flag(f.name), type=meta["type"], default=f.default, metavar=metavar,
                            help=meta["help"] + default)
