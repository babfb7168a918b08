"""One settings style and one result contract: every options class declares each setting once
(default, meaning, check), refuses unknown names by name, and no default is restated elsewhere in
the package; every OCP result speaks the same words; importing the package loads neither cvxpy
nor matplotlib."""
import ast
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

import sqpglide as sg
from sqpglide.collocation.ipm import IPMOptions
from sqpglide.collocation.scp_sparse import SCPOptions
from sqpglide.ocp.options import DenseCheckOptions, preferred
from sqpglide.problems import brachistochrone, goddard
from sqpglide.settings import Settings

CLASSES = [sg.SQPOptions, sg.CVPOptions, sg.CollocationOptions, SCPOptions, IPMOptions, DenseCheckOptions]
PACKAGE = Path(sg.__file__).parent

#: places where a setting's name is a parameter or key of something else, each with its reason
NOT_A_SETTING = {
    ("collocation/cvxpy_scp.py", "scp"): "the cvxpy comparator SCP's own parameters (another method)",
    ("collocation/ipopt.py", "solve_ipopt"): "IPOPT's own tolerance",
    ("cvp/transcription.py", "nlp"): "whether the NLP's Jacobians come sparse (a call's choice)",
    ("guidance/design.py", "design"): "the guidance design's own SQP iteration limit",
    ("guidance/design.py", "{}"): "the guidance design's options for its own minimize call",
    ("problems/pontryagin.py", "control_vector_iteration"): "the Pontryagin iteration's own limits",
    ("problems/van_der_pol.py", "{}"): "the reference integration's tolerance (solve_ivp)",
    ("qp/backends.py", "{}"): "a backend's capability (takes sparse matrices)",
    ("runs/runners.py", "_cvp_runner"): "the thesis runs' sampling (Table 4.4 reads the nodes)",
    ("sqp/hessian.py", "{}"): "continuation() clears the seed options of a continued run",
    ("sqp/solver.py", "minimize"): "minimize's scipy-style signature (qp_solver, DESIGN contract)",
    ("sugv/calibration.py", "family_member"): "the calibration's root-finding tolerance",
    ("sugv/simulate.py", "extremum"): "which extremum of a flight quantity, and its refinement",
    ("sugv/wind.py", "{}"): "a wind component's kind (a constant wind), not the CVP's interpolation",
    ("plots/history.py", ".get"): "a history row's recorded Hessian, read for the figure title",
}


def test_every_setting_is_declared_with_a_meaning_and_refused_by_name_when_unknown():
    for cls in CLASSES:
        assert issubclass(cls, Settings) and cls.names()
        for f in fields(cls):
            assert f.metadata.get("doc"), f"{cls.__name__}.{f.name} has no meaning"
        with pytest.raises(ValueError, match=r"unknown .*\['no_such_setting'\]") as info:
            cls.of({"no_such_setting": 1})
        assert cls.LABEL in str(info.value) and "\n" not in str(info.value)
        table = cls.table()
        assert all(f"``{name}``" in table for name in cls.names())


@pytest.mark.parametrize("cls, name, bad", [
    (sg.SQPOptions, "maxiter", -1), (sg.SQPOptions, "hessian", "newton"), (sg.SQPOptions, "tol", 0.0),
    (sg.CVPOptions, "kind", "spline"), (sg.CVPOptions, "qp_solver", "nosuch"),
    (sg.CVPOptions, "dt_max", -1.0),
    (sg.CollocationOptions, "nlp", "scp"), (sg.CollocationOptions, "degrees", 0),
    (SCPOptions, "acceptance", "both"), (IPMOptions, "maxiter", 0),
])
def test_a_refused_value_names_its_setting(cls, name, bad):
    with pytest.raises(ValueError, match=rf"^{cls.LABEL}: {name}"):
        cls.of({name: bad})


def test_dicts_merge_over_the_problems_preferred_settings_and_an_instance_is_taken_whole():
    ocp = sg.OCP(dynamics=lambda x, u, t: u, x0=[0.0], t_max=1.0, u_lower=[-1.0], u_upper=[1.0],
                 objective=lambda xf, tf: xf[0],
                 preferred=(sg.CollocationOptions(n_intervals=7, scp=SCPOptions(acceptance="merit")),))
    merged = preferred(ocp, sg.CollocationOptions, {"tol": 1e-5, "scp": {"maxiter": 9}})
    assert (merged.n_intervals, merged.tol) == (7, 1e-5)
    assert (merged.scp.acceptance, merged.scp.maxiter) == ("merit", 9)
    whole = preferred(ocp, sg.CollocationOptions, sg.CollocationOptions(tol=1e-5))
    assert whole.n_intervals == sg.CollocationOptions.default("n_intervals")
    assert preferred(ocp, sg.CVPOptions) == sg.CVPOptions()          # no CVP preference stated
    with pytest.raises(ValueError, match="OCP.preferred: CollocationOptions given more than once"):
        sg.OCP(dynamics=lambda x, u, t: u, x0=[0.0], t_max=1.0, u_lower=[-1.0], u_upper=[1.0],
               objective=lambda xf, tf: xf[0], preferred=(sg.CollocationOptions(), sg.CollocationOptions()))


def test_the_solvers_take_at_most_eight_parameters():
    import inspect
    for fn in (sg.solve_cvp, sg.solve_collocation):
        assert len(inspect.signature(fn).parameters) <= 8, fn.__name__
        assert "Options" in fn.__doc__ and "``kind``" in sg.solve_cvp.__doc__


def _setting_defaults(tree):
    """(where, owner, name, value) of every constant default or key of a settings name in tree:
    function parameters, dict literals, ``.get(name, constant)``."""
    names = {n for cls in CLASSES for n in cls.names()}
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            pos = a.posonlyargs + a.args
            pairs = list(zip(pos[len(pos) - len(a.defaults):], a.defaults))
            pairs += [(k, d) for k, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
            for arg, d in pairs:
                if arg.arg in names and isinstance(d, ast.Constant) and d.value is not None:
                    yield node.lineno, node.name, arg.arg, d.value
        elif isinstance(node, ast.Dict):
            for k, v in zip(node.keys, node.values):
                if isinstance(k, ast.Constant) and k.value in names and isinstance(v, ast.Constant):
                    yield k.lineno, "{}", k.value, v.value
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "get" \
                and len(node.args) == 2 and all(isinstance(x, ast.Constant) for x in node.args) \
                and node.args[0].value in names:
            yield node.lineno, ".get", node.args[0].value, node.args[1].value


def test_no_default_of_a_setting_is_stated_outside_its_class():
    """Walk the package for literals of the settings' names (a parameter default, a dict entry,
    a ``.get`` fallback): each is a second owner of a default unless it means something else
    (NOT_A_SETTING says what)."""
    owners = {Path(sys.modules[cls.__module__].__file__).resolve() for cls in CLASSES}
    stray = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.resolve() in owners:
            continue
        rel = path.relative_to(PACKAGE).as_posix()
        for line, owner, name, value in _setting_defaults(ast.parse(path.read_text())):
            if (rel, owner) not in NOT_A_SETTING:
                stray.append(f"{rel}:{line} {owner}: {name} = {value!r}")
    assert not stray, "defaults stated outside their settings class:\n" + "\n".join(stray)


def test_every_result_speaks_the_contract():
    """A CVP and a collocation result of the same problem: the same words, the same shapes, the
    objective in the problem's units, iterations over the whole solve, a Figure."""
    from matplotlib.figure import Figure
    ocp = brachistochrone.brachistochrone_ocp()
    cvp = sg.solve_cvp(ocp, 11, {"kind": "linear"}, **brachistochrone.GUESS)
    col = sg.solve_collocation(ocp, **brachistochrone.GUESS)
    t_opt = brachistochrone.brachistochrone_time()
    for res in (cvp, col):
        assert isinstance(res, sg.Result)
        assert res.converged and res.verified and res.diagnosis == ""
        assert res.status is sg.Status.SUCCESS and res.certificate == "kkt"
        assert res.objective == pytest.approx(t_opt, rel=2e-3) and res.t_f == pytest.approx(t_opt, rel=2e-3)
        t = np.linspace(0.0, res.t_f, 7)
        assert res.state(t).shape == (7, ocp.n_x) and res.control(t).shape == (7, ocp.n_u)
        assert res.state(0.5).shape == (ocp.n_x,) and res.control(0.5).shape == (ocp.n_u,)
        np.testing.assert_allclose(res.state(0.0), ocp.x0, atol=1e-9)
        assert isinstance(res.plot(), Figure)
    assert col.nit == sum(h["iterations"] for h in col.history) >= col.nlp.nit
    assert cvp.nit == cvp.nlp.nit
    assert isinstance(sg.plot_sqp_history(cvp.nlp.history), Figure)


def test_a_mesh_above_its_tolerance_is_certified_but_not_converged():
    """Goddard on its first mesh alone: the NLP is certified, the hp error estimate is not within
    tol, so the result is not converged and its diagnosis says why in one line."""
    col = sg.solve_collocation(goddard.goddard_ocp(), {"max_refinements": 0, "feasibility_refinements": 0},
                               **goddard.GUESS)
    assert col.certificate == "kkt" and not col.mesh_converged and not col.converged
    assert "hp refinement stopped" in col.diagnosis and "\n" not in col.diagnosis


def test_importing_the_package_loads_neither_cvxpy_nor_matplotlib():
    """Nor numba, until the glider is used (its names load on first access)."""
    code = ("import sys, sqpglide; "
            "print(','.join(m for m in ('cvxpy', 'matplotlib', 'numba') if m in sys.modules)); "
            "sqpglide.simulate; print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split("\n")[:2] == ["", "True"]


def test_the_examples_of_the_entry_points_hold():
    import doctest
    for fn in (sg.minimize, sg.solve_cvp, sg.solve_collocation):
        finder = doctest.DocTestFinder()
        runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
        tests = finder.find(fn, fn.__name__, globs={})
        assert tests and tests[0].examples, fn.__name__
        for t in tests:
            runner.run(t)
        assert runner.failures == 0, fn.__name__


def test_the_public_surface_is_documented_and_annotated():
    """numpydoc sections on every public function and class; every parameter annotated."""
    import inspect
    for name in sg.__all__:
        obj = getattr(sg, name)
        doc = inspect.getdoc(obj) or ""
        if inspect.isfunction(obj):
            assert "Parameters\n----------" in doc or not inspect.signature(obj).parameters, name
            assert "Returns\n-------" in doc, name
            sig = inspect.signature(obj)
            bare = [p.name for p in sig.parameters.values() if p.annotation is inspect.Parameter.empty
                    and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)]
            assert not bare and sig.return_annotation is not inspect.Signature.empty, (name, bare)
        elif inspect.isclass(obj) and not issubclass(obj, (Exception, int)):
            assert any(f"{s}\n{'-' * len(s)}" in doc for s in ("Parameters", "Attributes", "Settings")), name


def test_the_ipopt_twin_result_is_a_certified_result_like_the_others():
    """IPOPT on every mesh (its CasADi twin): a Status, our KKT residuals at its answer, and the
    same certificate and convergence as the interior point on the same problem."""
    pytest.importorskip("casadi")
    from sqpglide.collocation.ipopt import solve_ipopt
    ocp = brachistochrone.brachistochrone_ocp()
    ours = sg.solve_collocation(ocp, **brachistochrone.GUESS)
    twin = sg.solve_collocation(ocp, solve=solve_ipopt, **brachistochrone.GUESS)
    assert twin.status is sg.Status.SUCCESS and twin.nlp.ipopt_status == "Solve_Succeeded"
    assert twin.certificate == "kkt" and twin.converged and twin.verified
    assert twin.objective == pytest.approx(ours.objective, rel=1e-8)
    assert {h["solver"] for h in twin.history} == {"ipopt"}


def test_the_run_options_take_their_choices_from_the_layers_that_own_them():
    """``--colloc-qp cvxpy:PIQP`` is a backend the QP layer runs, so the run accepts it; an
    unknown cvxpy solver is refused by the QP layer's own check, named by the option."""
    from sqpglide.errors import InputError
    from sqpglide.qp.backends import available
    from sqpglide.runs.config import RunConfig, setting_choices
    RunConfig(colloc_qp="cvxpy:CLARABEL", qp_solver="cvxpy").validate()
    with pytest.raises(InputError, match=r"^--colloc-qp: cvxpy has no solver 'NOSUCH'"):
        RunConfig(colloc_qp="cvxpy:NOSUCH").validate()
    assert setting_choices("interp") == sg.CVPOptions.choices("kind")
    from sqpglide.cvp.options import CVP_HESSIANS
    assert setting_choices("hessian") == CVP_HESSIANS and "exact" in sg.SQPOptions.choices("hessian")
    assert setting_choices("nlp_solver") == sg.CVPOptions.choices("nlp_solver")
    assert list(setting_choices("qp_solver")) == available()
