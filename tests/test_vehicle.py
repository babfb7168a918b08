"""TOML loaders of airframes and scenarios: every validation path."""
import math
from pathlib import Path

import numpy as np
import pytest

import sqpglide as sg
from sqpglide.sugv.vehicle import load_airframe, load_scenario

GOOD_AF = """
[airframe]
name = "t"
mass = 250.0
Iy = 100.0
S = 1.0
cbar = 0.3
CL_alpha = 4.0
CL_Q = 0.0
CL_de = 1.0
CD_de = 0.01
k = 0.1
CD0 = 0.01
CM_alpha = -0.3
CM_Q = -2.0
CM_de = 0.15
"""


def write(tmp_path, text, name="f.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_airframe_roundtrip(tmp_path):
    af = load_airframe(write(tmp_path, GOOD_AF))
    assert af.mass == 250.0 and af.k == 0.1 and af.name == "t"
    assert set(af.to_dict()) == {"mass", "Iy", "S", "cbar", "CL_alpha", "CL_Q", "CL_de", "CD_de",
                                 "k", "CD0", "CM_alpha", "CM_Q", "CM_de"}


def test_e_and_AR_give_k(tmp_path):
    text = GOOD_AF.replace("k = 0.1\n", "e = 0.8\nAR = 9.0\n")
    af = load_airframe(write(tmp_path, text))
    assert af.k == pytest.approx(1 / (math.pi * 0.8 * 9.0))


def test_cd0_defaults_to_thesis_polar(tmp_path):
    af = load_airframe(write(tmp_path, GOOD_AF.replace("CD0 = 0.01\n", "")))
    assert af.CD0 == 0.0


@pytest.mark.parametrize("edit, msg", [
    (("mass = 250.0", ""), "missing field 'mass'"),
    (("mass = 250.0", "mass = -1.0"), "'mass' must be positive"),
    (("Iy = 100.0", "Iy = 0.0"), "'Iy' must be positive"),
    (("S = 1.0", "S = -2.0"), "'S' must be positive"),
    (("cbar = 0.3", "cbar = 0"), "'cbar' must be positive"),
    (("CL_alpha = 4.0", "CL_alpha = nan"), "must be finite"),
    (("CM_Q = -2.0", "CM_Q = inf"), "must be finite"),
    (("CL_de = 1.0", "CL_de = \"big\""), "expected a number"),
    (("CD0 = 0.01", "CD0 = 0.01\nwingspan = 3.0"), "unknown key 'wingspan'"),
    (("k = 0.1", ""), "missing field 'k'"),
    (("k = 0.1", "k = 0.1\ne = 0.8\nAR = 9"), "either 'k' or"),
    (("k = 0.1", "k = -0.1"), "'k' must be non-negative"),
])
def test_airframe_errors(tmp_path, edit, msg):
    with pytest.raises(sg.InputError, match=msg):
        load_airframe(write(tmp_path, GOOD_AF.replace(*edit)))


def test_file_errors(tmp_path):
    with pytest.raises(sg.InputError, match="no such file"):
        load_airframe(tmp_path / "missing.toml")
    with pytest.raises(sg.InputError, match="malformed TOML"):
        load_airframe(write(tmp_path, "[airframe\nmass = 1"))
    with pytest.raises(sg.InputError, match=r"missing table \[airframe\]"):
        load_airframe(write(tmp_path, "x = 1\n".replace("x", "provenance")))
    with pytest.raises(sg.InputError, match="unknown key"):
        load_airframe(write(tmp_path, GOOD_AF + "\n[extra]\na = 1\n"))
    with pytest.raises(sg.InputError, match="is a directory"):
        load_airframe(tmp_path)
    with pytest.raises(sg.InputError, match="neither a file nor a shipped airframe"):
        sg.get_airframe("no_such_airframe")


def test_shipped_data():
    assert {"reference", "thesis_polar_k0089", "thesis_polar_k0006"} <= set(sg.shipped_airframes())
    sc = sg.get_scenario("thesis")
    assert sc.t_max == 850.0
    assert sc.x0[0] == 216.0 and sc.x0[5] == 10000.0
    assert sc.alpha_bounds[1] == pytest.approx(np.deg2rad(2.65))
    assert sc.LF_max == 1.007
    assert sc.de_bounds == pytest.approx((0.0, np.deg2rad(6.0)))


SCEN = (Path(sg.__file__).parent / "data" / "scenarios" / "thesis.toml").read_text()


@pytest.mark.parametrize("edit, msg", [
    (("t_max = 850.0", ""), "missing field 't_max'"),
    (("t_max = 850.0", "t_max = -5.0"), "'t_max' must be positive"),
    (("V = 216.0", "V = 0.0"), "'V' must be positive"),
    (("h = 10000.0", "h = -1.0"), "'h' must be positive"),
    (("h = 10000.0", ""), "missing field 'h'"),
    (("LF_max = 1.007", "LF_max = nan"), "must be finite"),
    (("alpha_deg = [0.0, 2.65]", "alpha_deg = [3.0, 2.65]"), "lower bound above upper"),
    (("alpha_deg = [0.0, 2.65]", "alpha_deg = 2.65"), "must be a pair"),
    (("de_deg = [0.0, 6.0]", "de_deg = [0.0, 6.0]\nbeta_deg = [0, 1]"), "unknown key 'beta_deg'"),
    (("[bounds]", "[limits]"), "unknown key 'limits'"),
])
def test_scenario_errors(tmp_path, edit, msg):
    assert edit[0] in SCEN
    with pytest.raises(sg.InputError, match=msg):
        load_scenario(write(tmp_path, SCEN.replace(*edit, 1)))
