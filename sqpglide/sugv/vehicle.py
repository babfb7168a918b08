"""Airframe and scenario descriptions, loaded from TOML and validated.

Angles in the files carry a ``_deg`` suffix (the edges of the program speak
degrees); the dataclasses hold SI units and radians.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import InputError
from .model import params as P
from .units import DEG
from .wind import Wind, wind_from_spec


_AIRFRAME_REQUIRED = ("mass", "Iy", "S", "cbar", "CL_alpha", "CL_Q", "CL_de", "CD_de",
                      "CM_alpha", "CM_Q", "CM_de")
_AIRFRAME_OPTIONAL = ("name", "description", "k", "e", "AR", "CD0")
_POSITIVE = ("mass", "Iy", "S", "cbar")


@dataclass(frozen=True)
class Airframe:
    """Mass properties and aerodynamic derivatives (SI, per radian), Eqs. (3.32), (3.34).

    Parameters
    ----------
    mass, Iy : float
        Mass (kg) and pitch moment of inertia (kg m^2).
    S, cbar : float
        Reference area (m^2) and mean aerodynamic chord (m).
    CL_alpha, CL_Q, CL_de : float
        Lift derivatives: CL = CL_alpha alpha + CL_Q Q cbar / (2V) + CL_de de.
    CD_de, k, CD0 : float
        The polar CD = CD0 + k CL^2 + CD_de de (``k`` the induced-drag factor).
    CM_alpha, CM_Q, CM_de : float
        Pitch-moment derivatives: CM = CM_alpha alpha + CM_Q Q cbar / (2V) + CM_de de.
    name, description : str
        For reports (``sqpglide airframe --json``).
    """
    mass: float
    Iy: float
    S: float
    cbar: float
    CL_alpha: float
    CL_Q: float
    CL_de: float
    CD_de: float
    k: float
    CD0: float
    CM_alpha: float
    CM_Q: float
    CM_de: float
    name: str = "custom"
    description: str = ""

    def parameter_vector(self, g: float = 9.81) -> np.ndarray:
        """Flat float64 vector in the layout of :mod:`sqpglide.sugv.model.params`."""
        p = np.empty(P.N_PARAMS)
        for i, nm in enumerate(P.NAMES[:-1]):
            p[i] = getattr(self, nm)
        p[P.G] = g
        return p

    def to_dict(self) -> dict:
        """The numeric fields (SI, per radian) under the keys of ``sqpglide airframe --json``."""
        return {nm: float(getattr(self, nm)) for nm in P.NAMES[:-1]}

    def with_(self, **changes) -> "Airframe":
        """A copy with some fields changed (validated)."""
        out = replace(self, **changes)
        _validate_airframe_values(out.to_dict(), "airframe")
        return out


@dataclass(frozen=True)
class Scenario:
    """Release state (Table 4.2), constraint bounds (Table 4.3) and t_m.

    Parameters
    ----------
    x0 : ndarray, shape (7,)
        The release state (V, alpha, Q, theta, R, h, aleph) in m/s, rad, rad/s, rad, m, m, m.
    alpha_bounds, Q_bounds, de_bounds : tuple of float
        Bounds of the angle of attack (rad), the pitch rate (rad/s) and the elevator (rad).
    LF_max : float
        The load-factor bound (Eq. 4.43).
    t_max : float
        t_m, the latest stop (s).
    g : float
        Gravity (m/s^2).
    name : str
        For reports.
    wind : Wind
        The air mass (:mod:`sqpglide.sugv.wind`; default still air, as the thesis flies).
    """
    x0: np.ndarray                       # (V, alpha, Q, theta, R, h, aleph)
    alpha_bounds: tuple[float, float]
    Q_bounds: tuple[float, float]
    LF_max: float
    de_bounds: tuple[float, float]
    t_max: float
    g: float = 9.81
    name: str = "custom"
    wind: Wind = field(default_factory=Wind)

    def with_(self, **changes) -> "Scenario":
        return replace(self, **changes)


def _check_number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{where}: must be finite, got {value!r}")
    return v


def _check_keys(table: dict, allowed, where: str):
    for key in table:
        if key not in allowed:
            raise InputError(f"{where}: unknown key '{key}' (allowed: {', '.join(allowed)})")


def _validate_airframe_values(values: dict, where: str):
    for nm in _POSITIVE:
        if values[nm] <= 0.0:
            raise InputError(f"{where}: field '{nm}' must be positive, got {values[nm]!r}")
    if values["k"] < 0.0:
        raise InputError(f"{where}: field 'k' must be non-negative, got {values['k']!r}")
    if values["CD0"] < 0.0:
        raise InputError(f"{where}: field 'CD0' must be non-negative, got {values['CD0']!r}")


def _read_toml(path: Path) -> dict:
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a TOML file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: malformed TOML ({exc})") from None


def airframe_from_dict(data: dict, where: str = "airframe") -> Airframe:
    """Validate a mapping (the ``[airframe]`` table of a file) and build an :class:`Airframe`."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a table")
    _check_keys(data, _AIRFRAME_REQUIRED + _AIRFRAME_OPTIONAL, where)
    values = {}
    for nm in _AIRFRAME_REQUIRED:
        if nm not in data:
            raise InputError(f"{where}: missing field '{nm}'")
        values[nm] = _check_number(data[nm], f"{where}: field '{nm}'")
    if "k" in data:
        if "e" in data or "AR" in data:
            raise InputError(f"{where}: give either 'k' or both 'e' and 'AR', not both")
        values["k"] = _check_number(data["k"], f"{where}: field 'k'")
    elif "e" in data and "AR" in data:
        e = _check_number(data["e"], f"{where}: field 'e'")
        ar = _check_number(data["AR"], f"{where}: field 'AR'")
        if e <= 0 or ar <= 0:
            raise InputError(f"{where}: fields 'e' and 'AR' must be positive")
        values["k"] = 1.0 / (math.pi * e * ar)
    else:
        raise InputError(f"{where}: missing field 'k' (or both 'e' and 'AR')")
    values["CD0"] = _check_number(data.get("CD0", 0.0), f"{where}: field 'CD0'")
    _validate_airframe_values(values, where)
    name = data.get("name", "custom")
    desc = data.get("description", "")
    if not isinstance(name, str) or not isinstance(desc, str):
        raise InputError(f"{where}: 'name' and 'description' must be strings")
    return Airframe(name=name, description=desc, **values)


def load_airframe(path: "str | Path") -> Airframe:
    """An airframe from a TOML file.

    Parameters
    ----------
    path : str or Path
        A file with one ``[airframe]`` table (and optionally ``[provenance]``), in SI units per
        radian (``sqpglide airframe --json`` lists the keys).

    Returns
    -------
    Airframe

    Raises
    ------
    InputError
        A missing or unreadable file, a missing or unknown key, a value out of its range: one
        line naming the file and the field.
    """
    data = _read_toml(path)
    _check_keys(data, ("airframe", "provenance"), str(path))
    if "airframe" not in data:
        raise InputError(f"{path}: missing table [airframe]")
    return airframe_from_dict(data["airframe"], f"{path}: [airframe]")


def _bounds(table: dict, key: str, where: str, scale: float = 1.0) -> tuple[float, float]:
    if key not in table:
        raise InputError(f"{where}: missing field '{key}'")
    val = table[key]
    if not isinstance(val, list) or len(val) != 2:
        raise InputError(f"{where}: field '{key}' must be a pair [lower, upper]")
    lo = _check_number(val[0], f"{where}: field '{key}'[0]")
    hi = _check_number(val[1], f"{where}: field '{key}'[1]")
    if lo > hi:
        raise InputError(f"{where}: field '{key}' has lower bound above upper bound")
    return lo * scale, hi * scale


_RELEASE = ("V", "alpha_deg", "Q_deg_s", "theta_deg", "R", "h")


def scenario_from_dict(data: dict, where: str = "scenario") -> Scenario:
    """Validate the tables of a scenario file and build a :class:`Scenario`."""
    _check_keys(data, ("name", "description", "release", "bounds", "t_max", "g", "wind"), where)
    for tbl in ("release", "bounds"):
        if tbl not in data:
            raise InputError(f"{where}: missing table [{tbl}]")
        if not isinstance(data[tbl], dict):
            raise InputError(f"{where}: [{tbl}] must be a table")
    rel = data["release"]
    _check_keys(rel, _RELEASE, f"{where}: [release]")
    vals = {}
    for key in _RELEASE:
        if key not in rel:
            raise InputError(f"{where}: [release] missing field '{key}'")
        vals[key] = _check_number(rel[key], f"{where}: [release] field '{key}'")
    if vals["V"] <= 0:
        raise InputError(f"{where}: [release] field 'V' must be positive")
    if vals["h"] <= 0:
        raise InputError(f"{where}: [release] field 'h' must be positive (release above ground)")
    x0 = np.array([vals["V"], vals["alpha_deg"] * DEG, vals["Q_deg_s"] * DEG,
                   vals["theta_deg"] * DEG, vals["R"], vals["h"], 0.0])
    b = data["bounds"]
    bw = f"{where}: [bounds]"
    _check_keys(b, ("alpha_deg", "Q_deg_s", "LF_max", "de_deg"), bw)
    if "LF_max" not in b:
        raise InputError(f"{bw} missing field 'LF_max'")
    lf = _check_number(b["LF_max"], f"{bw} field 'LF_max'")
    if lf <= 0:
        raise InputError(f"{bw} field 'LF_max' must be positive")
    if "t_max" not in data:
        raise InputError(f"{where}: missing field 't_max'")
    t_max = _check_number(data["t_max"], f"{where}: field 't_max'")
    if t_max <= 0:
        raise InputError(f"{where}: field 't_max' must be positive")
    g = _check_number(data.get("g", 9.81), f"{where}: field 'g'")
    if g <= 0:
        raise InputError(f"{where}: field 'g' must be positive")
    name = data.get("name", "custom")
    if not isinstance(name, str):
        raise InputError(f"{where}: field 'name' must be a string")
    wind = wind_from_spec(data["wind"], f"{where}: [[wind]]") if "wind" in data else Wind()
    return Scenario(x0=x0, alpha_bounds=_bounds(b, "alpha_deg", bw, DEG),
                    Q_bounds=_bounds(b, "Q_deg_s", bw, DEG), LF_max=lf,
                    de_bounds=_bounds(b, "de_deg", bw, DEG), t_max=t_max, g=g, name=name, wind=wind)


def load_scenario(path: "str | Path") -> Scenario:
    """A scenario from a TOML file.

    Parameters
    ----------
    path : str or Path
        The release state, the bounds and t_m (the shipped ``thesis.toml`` shows the keys; angles
        in degrees there, named ``_deg``).

    Returns
    -------
    Scenario

    Raises
    ------
    InputError
        A missing or unreadable file, a missing or unknown key, a value out of its range.
    """
    return scenario_from_dict(_read_toml(path), str(path))


def data_dir(sub: str) -> Path:
    return Path(str(resources.files("sqpglide") / "data" / sub))


def shipped_airframes() -> list[str]:
    """The names of the airframes shipped with the package.

    Returns
    -------
    list of str
        Sorted; ``reference`` is the one reconstructed from the thesis' uncontrolled flight.
    """
    return sorted(p.stem for p in data_dir("airframes").glob("*.toml"))


def shipped_scenarios() -> list[str]:
    return sorted(p.stem for p in data_dir("scenarios").glob("*.toml"))


def _shipped_or_file(name_or_path, kind: str, sub: str, shipped: list[str], load):
    """A shipped item of ``sub`` by name, or a TOML file; else one InputError naming --kind."""
    s = str(name_or_path)
    if s in shipped:
        return load(data_dir(sub) / f"{s}.toml")
    if s.endswith(".toml") or "/" in s or Path(s).exists():
        return load(Path(s))
    raise InputError(f"--{kind}: '{s}' is neither a file nor a shipped {kind} ({', '.join(shipped)})")


def get_airframe(name_or_path: "str | Path | Airframe" = "reference") -> Airframe:
    """An airframe by name or file.

    Parameters
    ----------
    name_or_path : str, Path or Airframe
        A shipped airframe's name (``reference``, ``thesis_polar_k0089``, ...:
        :func:`shipped_airframes`), a TOML file (:func:`load_airframe`), or an Airframe (returned
        as it is).

    Returns
    -------
    Airframe

    Raises
    ------
    InputError
        Neither a shipped name nor a readable airframe file.
    """
    if isinstance(name_or_path, Airframe):
        return name_or_path
    return _shipped_or_file(name_or_path, "airframe", "airframes", shipped_airframes(), load_airframe)


def get_scenario(name_or_path: "str | Path | Scenario" = "thesis") -> Scenario:
    """A scenario by name or file.

    Parameters
    ----------
    name_or_path : str, Path or Scenario
        A shipped scenario's name (``thesis``), a TOML file (:func:`load_scenario`), or a Scenario
        (returned as it is).

    Returns
    -------
    Scenario

    Raises
    ------
    InputError
        Neither a shipped name nor a readable scenario file.
    """
    if isinstance(name_or_path, Scenario):
        return name_or_path
    return _shipped_or_file(name_or_path, "scenario", "scenarios", shipped_scenarios(), load_scenario)
