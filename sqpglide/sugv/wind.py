"""Wind profiles as data: :class:`Wind`, read from a number, a TOML profile or a scenario's
``[[wind]]`` tables, and compiled into the arrays the kernels evaluate
(:mod:`sqpglide.sugv.model.wind`).

A profile is a list of components, summed; each is a table with ``kind`` and its fields (SI
units; the horizontal wind W_x is positive for a tailwind, the vertical W_z positive up):

================  ==========================================================================
``constant``      ``speed`` (W_x), ``vertical`` (W_z, default 0)
``shear``         W_x = ``speed`` + ``gradient`` h (``gradient`` in 1/s)
``log``           W_x = ``speed`` ln(h/``roughness``)/ln(``reference_height``/``roughness``)
``power``         W_x = ``speed`` (h/``reference_height``)^``exponent``
``gust``          a 1-cosine gust: ``amplitude`` (W_x), ``vertical_amplitude`` (W_z, default 0),
                  ``start`` and ``duration`` (s)
``dryden``        seeded turbulence (``seed``): first-order Dryden (Gauss-Markov) processes
                  of intensity ``sigma`` and ``vertical_sigma`` (m/s, default 0), scale lengths
                  ``length`` (m, default 533 m, MIL-F-8785C at low altitude) at the airspeed
                  ``airspeed`` (m/s, default 200), sampled every ``dt`` (s, default 0.1) for
                  ``duration`` (s, default 900)
================  ==========================================================================
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .model.wind import CONSTANT, GUST, LOG, POWER, SERIES, SHEAR, WIND_COLS

#: the fields of each kind: required, then optional with their defaults
FIELDS = {
    "constant": (("speed",), {"vertical": 0.0}),
    "shear": (("speed", "gradient"), {}),
    "log": (("speed", "reference_height", "roughness"), {}),
    "power": (("speed", "reference_height", "exponent"), {}),
    "gust": (("amplitude", "start", "duration"), {"vertical_amplitude": 0.0}),
    "dryden": (("sigma", "seed"), {"vertical_sigma": 0.0, "length": 533.0, "airspeed": 200.0, "dt": 0.1,
                                   "duration": 900.0}),
}


@dataclass(frozen=True)
class Wind:
    """A wind profile: its component tables (as given) and their compiled arrays.

    ``components`` (K, WIND_COLS) and ``table`` are what the kernels read; ``spec`` is the list
    of component tables it was built from (for records and reports).  ``Wind()`` is still air.
    """
    spec: tuple = ()
    components: np.ndarray = field(default_factory=lambda: np.zeros((0, WIND_COLS)), repr=False)
    table: np.ndarray = field(default_factory=lambda: np.zeros(1), repr=False)

    @property
    def still(self) -> bool:
        """No component: still air (every kernel takes the still-air path, to the bit)."""
        return self.components.shape[0] == 0

    def describe(self) -> str:
        """One line: the components and their numbers."""
        if not self.spec:
            return "still air"
        return "; ".join(", ".join(f"{k}={v}" for k, v in c.items()) for c in self.spec)

    def horizontal(self, h, t=0.0) -> np.ndarray:
        """W_x (m/s) at altitudes h and times t."""
        from .model.wind import wind_array
        return wind_array(h, t, self.components, self.table)[..., 0]


def constant_wind(speed: float) -> Wind:
    """A constant horizontal wind of ``speed`` m/s (positive: a tailwind); 0 is still air."""
    return wind_from_spec([{"kind": "constant", "speed": float(speed)}]) if speed != 0.0 else Wind()


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _component(table: dict, where: str) -> dict:
    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a table with 'kind'")
    kind = table.get("kind")
    if kind not in FIELDS:
        raise InputError(f"{where}: kind must be one of {', '.join(FIELDS)}, got {kind!r}")
    required, optional = FIELDS[kind]
    unknown = [k for k in table if k != "kind" and k not in required and k not in optional]
    if unknown:
        raise InputError(f"{where}: unknown field '{unknown[0]}' for kind '{kind}' "
                         f"(fields: {', '.join(required + tuple(optional))})")
    out = {"kind": kind}
    for k in required:
        if k not in table:
            raise InputError(f"{where}: missing field '{k}' for kind '{kind}'")
        out[k] = _number(table[k], f"{where}: field '{k}'")
    for k, default in optional.items():
        out[k] = _number(table.get(k, default), f"{where}: field '{k}'")
    _check_ranges(out, where)
    return out


def _check_ranges(c: dict, where: str) -> None:
    positive = {"log": ("reference_height", "roughness"), "power": ("reference_height",),
                "gust": ("duration",), "dryden": ("length", "airspeed", "dt", "duration")}
    for k in positive.get(c["kind"], ()):
        if c[k] <= 0.0:
            raise InputError(f"{where}: field '{k}' must be positive, got {c[k]}")
    if c["kind"] == "log" and c["reference_height"] <= c["roughness"]:
        raise InputError(f"{where}: field 'reference_height' must exceed 'roughness'")
    if c["kind"] == "dryden" and (c["sigma"] < 0 or c["vertical_sigma"] < 0 or c["seed"] != int(c["seed"])
                                   or c["seed"] < 0):
        raise InputError(f"{where}: 'sigma' and 'vertical_sigma' must be >= 0 and 'seed' a whole number >= 0")


def wind_from_spec(spec, where: str = "wind") -> Wind:
    """A :class:`Wind` from a list of component tables (module docstring); each error is one
    line naming the component and the field."""
    if isinstance(spec, dict):
        spec = [spec]
    if not isinstance(spec, (list, tuple)):
        raise InputError(f"{where}: expected a list of component tables")
    comps = [_component(c, f"{where}[{i}]") for i, c in enumerate(spec)]
    rows, table = [], [0.0]
    for c in comps:
        rows += _rows(c, table)
    return Wind(tuple(comps), np.array(rows, dtype=float).reshape(-1, WIND_COLS), np.array(table))


def _rows(c: dict, table: list) -> list:
    kind = c["kind"]
    if kind == "constant":
        return [[CONSTANT, c["speed"], c["vertical"], 0, 0, 0]]
    if kind == "shear":
        return [[SHEAR, c["speed"], c["gradient"], 0, 0, 0]]
    if kind == "log":
        return [[LOG, c["speed"], c["roughness"], c["reference_height"], 0, 0]]
    if kind == "power":
        return [[POWER, c["speed"], c["exponent"], c["reference_height"], 0, 0]]
    if kind == "gust":
        return [[GUST, c["amplitude"], c["start"], c["duration"], c["vertical_amplitude"], 0]]
    rows = []
    for axis, sigma in ((0, c["sigma"]), (1, c["vertical_sigma"])):
        if sigma == 0.0:
            continue
        series = dryden_series(sigma, c["length"], c["airspeed"], c["dt"], c["duration"],
                               int(c["seed"]) * 2 + axis)
        rows.append([SERIES, 0.0, c["dt"], len(table), series.size, axis])
        table += series.tolist()
    return rows


def dryden_series(sigma: float, length: float, airspeed: float, dt: float, duration: float,
                  seed: int) -> np.ndarray:
    """A first-order Dryden (Gauss-Markov) gust velocity sampled every dt: the exact
    discretization u_{k+1} = a u_k + sigma sqrt(1 - a^2) eta_k, a = exp(-airspeed dt/length),
    eta ~ N(0, 1) from ``numpy.random.default_rng(seed)``, u_0 ~ N(0, sigma^2): stationary with
    variance sigma^2 and correlation time length/airspeed."""
    n = int(math.ceil(duration / dt)) + 1
    rng = np.random.default_rng(seed)
    eta = rng.standard_normal(n)
    a = math.exp(-airspeed * dt / length)
    u = np.empty(n)
    u[0] = sigma * eta[0]
    b = sigma * math.sqrt(1.0 - a * a)
    for k in range(1, n):
        u[k] = a * u[k - 1] + b * eta[k]
    return u


def inline_spec(text: str) -> list[dict]:
    """The component tables of an inline spec ``kind:field=value,...``, several joined by ``+``
    (e.g. ``dryden:sigma=1.5,seed=3+gust:amplitude=-8,start=300,duration=20``)."""
    comps = []
    for part in text.split("+"):
        kind, _, fields = part.partition(":")
        table = {"kind": kind.strip()}
        for item in filter(None, (f.strip() for f in fields.split(","))):
            key, eq, val = item.partition("=")
            try:
                table[key.strip()] = float(val)
            except ValueError:
                raise InputError(f"--wind: {item!r} in {text!r} is not field=number") from None
            if not eq:
                raise InputError(f"--wind: {item!r} in {text!r} is not field=number")
        comps.append(table)
    return comps


def parse_wind(value) -> Wind:
    """``--wind SPEC``: a number is a constant horizontal wind in m/s (positive: a tailwind), a
    path a TOML file of ``[[wind]]`` component tables, and ``kind:field=value,...`` (components
    joined by ``+``) the same tables inline (:func:`inline_spec`); a :class:`Wind` or None
    (still air) as it is."""
    if value is None or isinstance(value, Wind):
        return value or Wind()
    text = str(value)
    try:
        return constant_wind(_number(float(text), "--wind"))
    except ValueError:
        pass
    path = Path(text)
    if not path.is_file() and ":" in text:
        return wind_from_spec(inline_spec(text), "--wind")
    if not path.is_file():
        raise InputError(f"--wind: {text!r} is neither a number (m/s, positive: tailwind), a TOML file nor "
                         "kind:field=value,...")
    import tomllib
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: malformed TOML ({exc})") from None
    unknown = [k for k in data if k != "wind"]
    if unknown or "wind" not in data:
        got = f", got '{unknown[0]}'" if unknown else ""
        raise InputError(f"{path}: expected [[wind]] tables only{got}")
    return wind_from_spec(data["wind"], f"{path}: wind")
