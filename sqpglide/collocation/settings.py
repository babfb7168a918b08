"""What the collocation's solver settings share (:class:`.scp_sparse.SCPOptions`,
:class:`.ipm.IPMOptions`): each is a frozen dataclass whose fields are its settings, built by
:meth:`Settings.of` from an instance, a dict or keywords, an unknown name refused."""
from __future__ import annotations

from dataclasses import fields, replace
from typing import ClassVar


class Settings:
    """The constructor :meth:`of` of a frozen dataclass of settings; ``LABEL`` names the
    settings in the error for an unknown one."""
    LABEL: ClassVar[str] = "options"

    @classmethod
    def of(cls, options=None, **settings):
        """Settings from an instance, a dict of settings or keywords (keywords win)."""
        base = options if isinstance(options, cls) else cls(**cls.checked(options or {}))
        return replace(base, **cls.checked(settings)) if settings else base

    @classmethod
    def checked(cls, settings: dict) -> dict:
        """``settings`` when every name is a field, else a ValueError naming the unknown ones."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(settings) - known)
        if unknown:
            raise ValueError(f"{cls.LABEL}: unknown setting(s) {unknown} (known: {', '.join(sorted(known))})")
        return dict(settings)
