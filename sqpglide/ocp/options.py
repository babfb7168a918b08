"""What the settings of every transcription share (:class:`DenseCheckOptions`), and how a
problem's preferred settings are found (:func:`preferred`)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..settings import Settings, with_table, option, positive


@with_table
@dataclass(frozen=True)
class DenseCheckOptions(Settings):
    """The setting of the dense re-simulation that verifies an optimum
    (:func:`sqpglide.ocp.verify.dense_verify`), shared by the CVP and the collocation options."""
    LABEL: ClassVar[str] = "options"
    dense_dt: float | None = option(None, "step of the dense re-simulation that verifies the optimum "
                                    "(seconds of the problem's time; None: 1/5000 of the horizon)",
                                    check=positive(allow_none=True))


def preferred(ocp, cls: type[Settings], options=None, label: str | None = None) -> Settings:
    """The settings ``cls`` of a solve of ``ocp``: the problem's preferred ones (the instance of
    ``cls`` in ``ocp.preferred``, else the class's defaults) with ``options`` over them (a dict,
    nested dicts merged into nested settings; an instance of ``cls`` is taken whole)."""
    base = next((s for s in ocp.preferred if type(s) is cls), None)
    return (cls() if base is None else base).updated(options, label)
