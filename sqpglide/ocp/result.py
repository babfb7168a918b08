"""The one result contract of the package's OCP solves: :class:`Result`, the base of
:class:`sqpglide.cvp.solve.CVPResult` and :class:`sqpglide.collocation.solve.CollocationResult`
(whose NLP may be our SQP, the SCP, the interior point or IPOPT).

Each word has one meaning on every result:

``converged``
    the NLP ended with a certificate (``certificate``: ``"kkt"``, or ``"nonsmooth"`` where PCHIP
    kinks) and, for collocation, the hp mesh is within its tolerance (``mesh_converged``);
``verified``
    the dense re-simulation of the control agrees with the NLP (final time, objective, the stop)
    and meets every path constraint (``verification`` holds the report);
``status``
    how the NLP ended, a :class:`sqpglide.Status`;
``diagnosis``
    one line saying why the result is not converged or not verified ("" when it is both);
``objective``, ``t_f``
    in the problem's units (not scaled);
``nit``
    NLP iterations over the whole solve (every mesh, every sample or feasibility round);
``state(t)``, ``control(t)``
    arrays of shape (len(t), n_x) and (len(t), n_u) for a 1-D ``t``, (n,) for a scalar ``t``;
``multipliers``
    in :func:`sqpglide.minimize`'s sign convention;
``plot()``
    a matplotlib Figure of the states, the controls and the path constraints.

Run records (:mod:`sqpglide.runs.runners`) read these and add no rule of their own.
"""
from __future__ import annotations

import numpy as np

from ..errors import Status
from .lowering import LoweredResult


class Result(LoweredResult):
    """The contract every OCP result keeps (see the module docstring).

    Attributes
    ----------
    transcription
        The transcription of the (lowered) problem the NLP was stated on.
    nlp : scipy.optimize.OptimizeResult
        The (last) NLP solver's result.
    z : ndarray
        The NLP's optimal variables (scaled).
    verification : dict
        The dense re-simulation's report (:func:`sqpglide.ocp.verify.dense_verify`).
    wall_time : float
        Seconds the solve took.
    extra : dict
        What a transcription adds (sample rounds, a graze, the final mesh's start).

    Notes
    -----
    A subclass defines the hooks :attr:`objective`, :attr:`t_f`, :attr:`certificate`,
    :attr:`verified`, :attr:`nit`, :meth:`state` and :meth:`control`; :attr:`mesh_converged` is
    True unless the transcription refines a mesh.
    """

    # --- hooks ------------------------------------------------------------------------------
    @property
    def objective(self) -> float:
        """The objective in the problem's units."""
        raise NotImplementedError

    @property
    def t_f(self) -> float:
        """The final time, in the problem's time."""
        raise NotImplementedError

    @property
    def certificate(self) -> str | None:
        """``"kkt"``, ``"nonsmooth"``, or None when the NLP has none."""
        raise NotImplementedError

    @property
    def verified(self) -> bool:
        """The dense re-simulation agrees with the NLP and meets every path constraint."""
        raise NotImplementedError

    @property
    def nit(self) -> int:
        """NLP iterations over the whole solve."""
        raise NotImplementedError

    def state(self, t):
        """The state at times ``t`` of the problem's time."""
        raise NotImplementedError

    def control(self, t):
        """The control at times ``t`` of the problem's time."""
        raise NotImplementedError

    @property
    def mesh_converged(self) -> bool:
        """The mesh is within its tolerance (True for a transcription without refinement)."""
        return True

    # --- shared -----------------------------------------------------------------------------
    @property
    def status(self) -> Status:
        """How the (last) NLP ended."""
        return Status(int(self.nlp.status))

    @property
    def converged(self) -> bool:
        """The NLP certified (``certificate``) and the mesh within its tolerance."""
        return bool(self.nlp.success and self.certificate is not None and self.mesh_converged)

    @property
    def message(self) -> str:
        """The NLP's message."""
        return str(self.nlp.message)

    @property
    def diagnosis(self) -> str:
        """Why the result is not converged or not verified, in one line ("" when it is both)."""
        why = []
        if not self.nlp.success:
            why.append(f"the NLP stopped: {self.message}")
        elif self.certificate is None:
            why.append("the NLP ended without a certificate")
        if not self.mesh_converged:
            why.append(self.mesh_diagnosis())
        if not self.verified:
            why.append(self.verification_diagnosis())
        return "; ".join(why)

    def mesh_diagnosis(self) -> str:
        """Why the mesh is not within its tolerance (a hook of refining transcriptions)."""
        return "the mesh is not within its tolerance"

    def verification_diagnosis(self) -> str:
        """What the dense re-simulation found: its gaps to the NLP and its worst violation."""
        ver = self.verification
        parts = []
        if not ver.get("agrees", False):
            parts.append(f"the re-simulation departs from the NLP (objective gap "
                         f"{ver.get('objective_gap', np.nan):.1e}, t_f gap {ver.get('t_f_gap', np.nan):.1e})")
        worst = max(((v.get("relative", 0.0), name) for name, v in ver.get("violations", {}).items()),
                    default=(0.0, ""))
        if worst[0] > 0:
            parts.append(f"its worst path violation is {worst[0]:.1e} relative ({worst[1]})")
        return "not verified: " + ", ".join(parts) if parts else "not verified"

    @property
    def kkt(self) -> dict | None:
        """The NLP's KKT residuals (None where the solver reports none)."""
        return self.nlp.get("kkt")

    @property
    def multipliers(self) -> dict | None:
        """The NLP's multipliers in :func:`sqpglide.minimize`'s convention (grad f = J_eq' l_eq
        + J_ineq' l_ineq + l_lower - l_upper, l_ineq >= 0); None where the solver gives none."""
        return self.nlp.get("multipliers")

    @property
    def history(self) -> list:
        """The NLP's per-iteration records."""
        return list(self.nlp.get("history", []))

    def plot(self, t=None, fig=None):
        """A matplotlib Figure of the states, the controls and the path constraints over ``t``
        (default: 400 points on [0, t_f]) (:func:`sqpglide.plots.plot_result`)."""
        from ..plots import plot_result
        return plot_result(self, t=t, fig=fig)


def as_points(t, values: np.ndarray) -> np.ndarray:
    """``values`` (len(t), n) for a 1-D ``t``, its one row (n,) for a scalar ``t``: the shape
    convention of :meth:`Result.state` and :meth:`Result.control`."""
    values = np.asarray(values, dtype=float)
    columns = values.shape[-1] if values.ndim == 2 else max(values.size // max(np.size(t), 1), 0)
    if np.ndim(t) == 0:
        return values.reshape(columns)
    return values.reshape(np.size(t), columns)
