"""The one style of every settings object of the package (:class:`sqpglide.sqp.options.SQPOptions`,
:class:`sqpglide.cvp.options.CVPOptions`, :class:`sqpglide.collocation.options.CollocationOptions`,
:class:`sqpglide.collocation.ipm.IPMOptions`, :class:`sqpglide.collocation.scp_sparse.SCPOptions`).

Each is a frozen dataclass whose fields are declared once by :func:`option`: the default, a one-line
meaning and a check (choices, a least count, a positive number, a flag, a callable).  The check runs
when the object is made, so a settings object that exists is valid.  :meth:`Settings.of` builds one from
an instance, a dict or keywords and refuses an unknown name, naming it; :meth:`Settings.table` writes
the fields as the reST table of the API reference.  A field whose value is itself a settings object
(``CVPOptions.sqp``, ``CollocationOptions.scp``) accepts a dict of that class's fields.
"""
from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields, replace
from typing import Callable, ClassVar

import numpy as np


def option(default, doc: str, *, check: Callable | None = None, nested: type | None = None):
    """One declared setting: its ``default``, a one-line meaning ``doc`` and a ``check(label, name,
    value)`` that raises ValueError (e.g. :func:`one_of`, :func:`count`, :func:`positive`);
    ``nested``: a :class:`Settings` class whose instance (or a dict of its fields) the value is."""
    meta = {"doc": doc, "check": check, "nested": nested}
    if nested is not None:
        return field(default_factory=nested, metadata=meta)
    if isinstance(default, (dict, list)):
        raise TypeError("option: a mutable default needs a factory")
    return field(default=default, metadata=meta)


def _fail(label: str, name: str, what: str, value) -> None:
    raise ValueError(f"{label}: {name} must be {what}, got {value!r}")


class OneOf:
    """A check: the value is one of ``choices`` (a tuple, or a callable returning the installed
    ones), or None when ``allow_none``."""

    def __init__(self, choices, allow_none: bool = False):
        self._choices, self.allow_none = choices, allow_none

    @property
    def choices(self) -> tuple:
        return tuple(self._choices() if callable(self._choices) else self._choices)

    def __call__(self, label, name, value):
        if (value is None and self.allow_none) or value in self.choices:
            return
        _fail(label, name, f"one of {', '.join(map(repr, self.choices))}", value)


def one_of(choices, allow_none: bool = False) -> OneOf:
    """The check :class:`OneOf`."""
    return OneOf(choices, allow_none)


def count(minimum: int, allow_none: bool = False):
    """A check: an integer of at least ``minimum`` (or None when ``allow_none``)."""
    def check(label, name, value):
        if value is None and allow_none:
            return
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
            _fail(label, name, f"an integer of at least {minimum}", value)
    return check


def positive(allow_none: bool = False, allow_zero: bool = False):
    """A check: a finite number above zero (at least zero with ``allow_zero``), or None."""
    def check(label, name, value):
        if value is None and allow_none:
            return
        ok = not isinstance(value, bool) and isinstance(value, (int, float, np.floating, np.integer)) \
            and np.isfinite(value) and (value >= 0 if allow_zero else value > 0)
        if not ok:
            _fail(label, name, "a non-negative number" if allow_zero else "a positive number", value)
    return check


def flag(allow_none: bool = False):
    """A check: True or False (or None when ``allow_none``)."""
    def check(label, name, value):
        if (value is None and allow_none) or isinstance(value, (bool, np.bool_)):
            return
        _fail(label, name, "True or False", value)
    return check


def callable_or_none(label, name, value):
    """A check: a callable, or None."""
    if value is not None and not callable(value):
        raise ValueError(f"{label}: {name} must be callable, got {type(value).__name__}")


@dataclass(frozen=True)
class Settings:
    """The base of every settings class: checks each declared field when an instance is made,
    builds instances from dicts (:meth:`of`), and writes its table (:meth:`table`).  ``LABEL``
    names the settings in every error; a subclass adds cross-field rules in :meth:`check`."""
    LABEL: ClassVar[str] = "options"
    #: what one of them is called in the error for an unknown name
    NOUN: ClassVar[str] = "setting"

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            nested = f.metadata.get("nested")
            if nested is not None:
                if not isinstance(value, nested):
                    object.__setattr__(self, f.name, nested.of(value, label=f"{self.LABEL}: {f.name}"))
                continue
            check = f.metadata.get("check")
            if check is not None:
                check(self.LABEL, f.name, value)
        self.check()

    def check(self) -> None:
        """Rules across fields (a ValueError naming them); none by default."""

    @classmethod
    def names(cls) -> tuple:
        """The declared settings, in order."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def of(cls, options=None, label: str | None = None, **settings):
        """Settings from an instance, a dict of settings or None, with ``settings`` (keywords)
        over them; an unknown name raises a ValueError naming it (and ``label``, the place it
        came from, when given)."""
        if options is not None and not isinstance(options, (cls, dict)):
            raise ValueError(f"{label or cls.LABEL}: expected {cls.__name__} or a dict of its settings, "
                             f"got {type(options).__name__}")
        if isinstance(options, cls):
            return options.updated(settings, label)
        return cls(**cls.checked({**(options or {}), **settings}, label))

    def updated(self, settings: dict | None, label: str | None = None):
        """A copy with ``settings`` (a dict, or an instance of this class taken whole) over these."""
        if isinstance(settings, type(self)):
            return settings
        if settings is not None and not isinstance(settings, dict):
            raise ValueError(f"{label or self.LABEL}: expected {type(self).__name__} or a dict of its "
                             f"settings, got {type(settings).__name__}")
        if not settings:
            return self
        given = self.checked(settings, label)
        for f in fields(self):
            if f.metadata.get("nested") is not None and isinstance(given.get(f.name), dict):
                where = f"{label or self.LABEL}: {f.name}"
                given[f.name] = getattr(self, f.name).updated(given[f.name], where)
        return replace(self, **given)

    @classmethod
    def checked(cls, settings: dict, label: str | None = None) -> dict:
        """``settings`` when every name is a field, else a ValueError naming the unknown ones."""
        known = cls.names()
        unknown = sorted(set(settings) - set(known))
        if unknown:
            raise ValueError(f"{label or cls.LABEL}: unknown {cls.NOUN}(s) {unknown} "
                             f"(known: {', '.join(known)})")
        return dict(settings)

    def as_dict(self) -> dict:
        """Every setting by name, the values as they are (nested settings as objects)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def doc(cls, name: str) -> str:
        """The one-line meaning of setting ``name``."""
        return next(f.metadata.get("doc", "") for f in fields(cls) if f.name == name)

    @classmethod
    def default(cls, name: str):
        """The declared default of setting ``name``."""
        f = next(f for f in fields(cls) if f.name == name)
        return f.default_factory() if f.default is MISSING else f.default

    @classmethod
    def choices(cls, name: str) -> tuple | None:
        """The allowed values of setting ``name`` when its check is :func:`one_of`, else None."""
        check = next(f for f in fields(cls) if f.name == name).metadata.get("check")
        return check.choices if isinstance(check, OneOf) else None

    @classmethod
    def table(cls) -> str:
        """The settings as a reST table: name, default, meaning (the API reference's tables)."""
        rows = []
        for f in fields(cls):
            nested = f.metadata.get("nested")
            default = f":class:`{nested.__name__}`" if nested is not None else f"``{f.default!r}``"
            rows.append((f"``{f.name}``", default, f.metadata.get("doc", "")))
        head = ("setting", "default", "meaning")
        widths = [max(len(r[i]) for r in rows + [head]) for i in range(3)]
        rule = "  ".join("=" * w for w in widths)

        def line(r):
            return "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()
        return "\n".join([rule, line(head), rule, *map(line, rows), rule])


def with_table(cls):
    """A class decorator (above ``@dataclass``): the settings' table appended to the class's
    docstring under a "Settings" heading, so that the API reference lists them."""
    cls.__doc__ = (cls.__doc__ or "").rstrip() + "\n\n    Settings\n    --------\n    " + \
        cls.table().replace("\n", "\n    ") + "\n"
    return cls


def options_table(cls):
    """A function decorator: the ``{options}`` mark of its numpydoc docstring replaced by the
    table of the settings class ``cls`` (the entry points' "Options" sections)."""
    def decorate(fn):
        fn.__doc__ = fn.__doc__.replace("{options}", cls.table().replace("\n", "\n    "))
        return fn
    return decorate
