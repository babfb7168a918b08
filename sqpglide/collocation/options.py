"""The settings of :func:`sqpglide.solve_collocation`: :class:`CollocationOptions`, each declared
once with its default, its meaning and its check; the NLP solvers' own settings are nested in it
(:class:`.scp_sparse.SCPOptions`, :class:`.ipm.IPMOptions`)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..ocp.options import DenseCheckOptions
from ..settings import with_table, count, flag, one_of, option, positive
from .ipm import IPMOptions
from .scp_sparse import SCPOptions

#: the NLP solvers of the collocation: the interior point (with the sparse SCP as its fallback on
#: a mesh where it finds no step), or the sparse SCP alone
NLPS = ("ipm", "scp_sparse")
#: how a refined mesh gets its initial guess (:func:`.mesh.transfer`)
TRANSFERS = ("polynomials", "simulate")


def _check_degrees(label, name, value):
    d = np.asarray(value)
    if d.size == 0 or d.dtype.kind not in "iu" or np.any(d < 1):
        raise ValueError(f"{label}: {name} must be a positive integer or a sequence of them, got {value!r}")


def _check_fraction(label, name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not 0 < value <= 1:
        raise ValueError(f"{label}: {name} must be a number in (0, 1], got {value!r}")


@with_table
@dataclass(frozen=True)
class CollocationOptions(DenseCheckOptions):
    """The settings of :func:`sqpglide.solve_collocation` (a dict of them is accepted and checked,
    nested dicts merged into ``scp`` and ``ipm``; a problem states its preferred ones in
    ``OCP.preferred``)."""
    LABEL: ClassVar[str] = "collocation options"
    n_intervals: int = option(10, "equal mesh intervals of the initial mesh", check=count(1))
    n_graded: int = option(0, "nodes of the exponential grid (Eqs. 4.48-4.51) that replace the intervals "
                           "before graded_until (0: none)", check=count(0))
    chi: float = option(1000.0, "spacing factor of that exponential grid", check=positive())
    graded_until: float = option(0.02, "fraction of t_f the graded part covers", check=_check_fraction)
    degrees: object = option(4, "LG points per interval of the initial mesh (one, or one per interval)",
                             check=_check_degrees)
    tol: float = option(1e-6, "the hp refinement's tolerance on every interval's estimated relative error",
                        check=positive())
    max_refinements: int = option(10, "error-driven hp refinements at most", check=count(0))
    max_points: int = option(4000, "LG points at most", check=count(1))
    nlp: str = option("ipm", "the NLP solver of every mesh: 'ipm' (interior point, sparse SCP as its "
                      "fallback) or 'scp_sparse'", check=one_of(NLPS))
    scp: SCPOptions = option(None, "settings of the sparse SCP (SCPOptions)", nested=SCPOptions)
    ipm: IPMOptions = option(None, "settings of the interior point (IPMOptions)", nested=IPMOptions)
    transfer: str = option("polynomials", "how a refined mesh gets its guess: 'polynomials' (the previous "
                           "solution's) or 'simulate' (the states re-integrated under the previous control)",
                           check=one_of(TRANSFERS))
    warm_starts: bool = option(True, "every solve after the first starts from the previous one's penalty "
                               "and multipliers (mesh.warm_start)", check=flag())
    # Goddard's thrust leaves its bound for the singular arc by 0.4 of its box; with 0.5 that
    # junction went undetected and its interval's error kept the refinement from settling
    switch_jump: float = option(0.25, "the control change between consecutive LG points, as a share of its "
                                "box, that counts as a switch (mesh.switches)", check=positive())
    feasibility_refinements: int = option(4, "rounds of check points and splits where the dense "
                                          "re-simulation violates a bound", check=count(0))
    feasibility_tol: float = option(2.5e-4, "relative dense violation those rounds aim below",
                                    check=positive())
    verify_tol: float = option(1e-3, "relative tolerance of the verification (path, t_f, objective)",
                               check=positive())
