"""Hessian choices of the SQP: dense BFGS, block-diagonal BFGS and SR1 over given blocks."""
from dataclasses import replace

import numpy as np
import pytest

import sqpglide as sg
from sqpglide.sqp.hessian import (BlockBFGS, CurvatureStep, Element, FiniteDifferenceHessian, PartitionedQN,
                                  check_blocks,
                                  colouring, make_hessian)


def _chain(x):
    """A sum of 2-variable Rosenbrock blocks; optimum x = 1, f = 0."""
    x = np.asarray(x)
    return float(np.sum(100.0 * (x[1::2] - x[::2] ** 2) ** 2 + (1.0 - x[::2]) ** 2))


BLOCKS = [np.array([0, 1]), np.array([2, 3]), np.array([4, 5])]


@pytest.mark.parametrize("hessian", ["bfgs", "block-bfgs", "block-sr1"])
def test_every_hessian_finds_the_known_optimum_of_a_block_separable_problem(hessian):
    opts = {"hessian": hessian, "maxiter": 300}
    if hessian != "bfgs":
        opts["blocks"] = BLOCKS
    # a linear equality couples the blocks: x0 + x2 + x4 = 3 holds at the optimum
    con = {
        "type": "eq",
        "fun": lambda x: x[0] + x[2] + x[4] - 3.0,
        "jac": lambda x: np.array([1, 0, 1, 0, 1, 0.0]),
    }
    r = sg.minimize(_chain, np.full(6, -0.5), constraints=[con], options=opts)
    assert r.success, r.message
    np.testing.assert_allclose(r.x, np.ones(6), atol=1e-4)
    assert {h["hessian"] for h in r.history} == {hessian}


def test_the_block_hessian_is_block_diagonal_and_positive_definite():
    h = BlockBFGS(6, BLOCKS, update="sr1")
    rng = np.random.default_rng(0)
    for _ in range(5):
        s, y = rng.normal(size=6), rng.normal(size=6)   # indefinite curvature pairs
        h.update(CurvatureStep(s, y))
    B = h.matrix()
    off = B.copy()
    for b in BLOCKS:
        off[np.ix_(b, b)] = 0.0
    assert np.all(off == 0.0)
    assert np.linalg.eigvalsh(B).min() > 0.0


def test_block_options_are_validated():
    with pytest.raises(ValueError, match="blocks: variable 2 is in 0 blocks"):
        check_blocks([[0, 1], [3]], 4)
    with pytest.raises(ValueError, match="is in 2 blocks"):
        check_blocks([[0, 1], [1, 2, 3]], 4)
    with pytest.raises(ValueError, match="needs 'blocks'"):
        make_hessian("block-sr1", 3)
    with pytest.raises(ValueError, match="hessian must be one of"):
        sg.minimize(_chain, np.zeros(2), options={"hessian": "newton"})
    with pytest.raises(ValueError, match="hessian_init"):
        make_hessian("bfgs", 3, init=np.eye(2))


# -- overlapping elements: the chained Rosenbrock function ------------------------------------
N_CHAIN = 8


def _chained(x):
    """sum_i 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2: elements over (x_i, x_{i+1}) that overlap."""
    x = np.asarray(x)
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


def _chained_grad_of(i, x):
    a, b = x[i], x[i + 1]
    return np.array([-400.0 * a * (b - a * a) - 2.0 * (1.0 - a), 200.0 * (b - a * a)])


def _chained_elements(x):
    x = np.asarray(x, dtype=float)
    none = np.zeros(0, dtype=int)
    return [Element(np.array([i, i + 1]), _chained_grad_of(i, x), none, np.zeros((0, 2)), none,
                    np.zeros((0, 2))) for i in range(N_CHAIN - 1)]


def _chained_hessian(x):
    H = np.zeros((N_CHAIN, N_CHAIN))
    for i in range(N_CHAIN - 1):
        a, b = x[i], x[i + 1]
        H[i, i] += 1200.0 * a * a - 400.0 * b + 2.0
        H[i, i + 1] += -400.0 * a
        H[i + 1, i] += -400.0 * a
        H[i + 1, i + 1] += 200.0
    return H


def test_element_gradients_add_up_to_the_gradient():
    x = np.linspace(-1.0, 1.2, N_CHAIN)
    g = np.zeros(N_CHAIN)
    for e in _chained_elements(x):
        g[e.variables] += e.lagrangian_gradient(np.zeros(0), np.zeros(0))
    h = 1e-6
    fd = np.array([(_chained(x + h * np.eye(N_CHAIN)[i]) - _chained(x - h * np.eye(N_CHAIN)[i])) / (2 * h)
                   for i in range(N_CHAIN)])
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("hessian", ["partitioned-sr1", "partitioned-bfgs", "fd"])
def test_element_hessians_find_the_optimum_with_fewer_iterations_than_dense_bfgs(hessian):
    x0 = np.full(N_CHAIN, -0.5)
    jac = _grad
    dense = sg.minimize(_chained, x0, jac=jac, options={"maxiter": 500})
    r = sg.minimize(_chained, x0, jac=jac, options={"hessian": hessian, "elements": _chained_elements,
                                                  "maxiter": 500})
    assert dense.success and r.success, r.message
    np.testing.assert_allclose(r.x, np.ones(N_CHAIN), atol=1e-4)
    assert r.nit < dense.nit
    assert {h["hessian"] for h in r.history} == {hessian}


def _grad(x):
    g = np.zeros(N_CHAIN)
    for e in _chained_elements(x):
        g[e.variables] += e.grad
    return g


def test_the_colouring_separates_the_variables_of_every_element():
    variables = [np.array([i, i + 1, i + 2]) for i in range(N_CHAIN - 2)]
    groups = colouring(variables, N_CHAIN)
    assert sorted(np.concatenate(groups).tolist()) == list(range(N_CHAIN))
    for v in variables:
        for g in groups:
            assert np.intersect1d(v, g).size <= 1
    assert len(groups) == 3                  # a band of width 3 needs exactly 3 colours


def test_the_finite_difference_hessian_matches_the_analytic_one_where_it_is_convex():
    x = np.linspace(0.8, 1.1, N_CHAIN)
    H = _chained_hessian(x)
    assert np.linalg.eigvalsh(H).min() > 0            # no clipping at this point
    fd = FiniteDifferenceHessian(N_CHAIN, _chained_elements)
    B = fd.compute(x, _chained_elements(x), np.zeros(0), np.zeros(0))
    np.testing.assert_allclose(B, H, rtol=1e-3, atol=1e-2)
    assert fd.evaluations == 2                        # two colours for a band of width 2


def test_the_finite_difference_hessian_keeps_its_last_matrix_where_a_difference_is_not_finite():
    """A perturbed point where the functions fail (a flight that diverges) gives a NaN column;
    the matrix of the last point stays, and the count says so."""
    x = np.linspace(0.8, 1.1, N_CHAIN)

    def failing(z):
        els = _chained_elements(z)
        if np.any(np.abs(z - x) > 0.0):
            els[0] = replace(els[0], grad=np.full(2, np.nan))
        return els
    fd = FiniteDifferenceHessian(N_CHAIN, failing)
    B0 = fd.compute(x, _chained_elements(x), np.zeros(0), np.zeros(0))
    np.testing.assert_array_equal(B0, np.eye(N_CHAIN))       # the start matrix, kept
    assert fd.nonfinite == 1
    good = FiniteDifferenceHessian(N_CHAIN, _chained_elements)
    B1 = good.compute(x, _chained_elements(x), np.zeros(0), np.zeros(0))
    assert np.all(np.isfinite(B1)) and good.nonfinite == 0
    fd.elements = _chained_elements
    np.testing.assert_allclose(fd.compute(x, _chained_elements(x), np.zeros(0), np.zeros(0)), B1)
    assert fd.nonfinite == 1


def test_the_partitioned_matrix_is_positive_definite_after_indefinite_pairs():
    h = PartitionedQN(N_CHAIN, update="sr1")
    rng = np.random.default_rng(1)
    x = rng.normal(size=N_CHAIN)
    old = _chained_elements(x)
    for _ in range(4):
        x_new = x + 0.1 * rng.normal(size=N_CHAIN)
        new = _chained_elements(x_new)
        h.update_elements(x_new - x, old, new, np.zeros(0), np.zeros(0))
        x, old = x_new, new
    B = h.matrix()
    assert np.linalg.eigvalsh(B).min() > 0.0
    assert np.all(B[np.abs(np.subtract.outer(np.arange(N_CHAIN), np.arange(N_CHAIN))) > 1] == 0.0)


def test_partitioned_options_are_validated():
    with pytest.raises(ValueError, match="needs 'elements'"):
        sg.minimize(_chained, np.zeros(N_CHAIN), options={"hessian": "partitioned-sr1"})


def test_sr1_learns_nothing_from_a_step_below_the_noise_of_finite_difference_gradients():
    """A 1e-9 step with a gradient difference carrying 1e-9 of rounding noise would put
    r r'/(s'r) of order 1 / 1e-9 into the matrix; such steps are skipped, longer ones are not."""
    from sqpglide.sqp.hessian import SR1_MIN_STEP, update_block
    H = np.eye(2)
    A = np.array([[3.0, 1.0], [1.0, 2.0]])
    noise = np.array([1e-9, -1e-9])
    s = np.array([1e-9, 0.0])
    H1, _, _ = update_block(H, True, s, A @ s + noise, "sr1", 0.2)
    np.testing.assert_array_equal(H1, H)
    s = np.array([10 * SR1_MIN_STEP, 0.0])
    H2, _, _ = update_block(H, True, s, A @ s, "sr1", 0.2)
    np.testing.assert_allclose(H2 @ s, A @ s)            # the secant condition holds


# -- re-seeding where the SQP crawls -------------------------------------------------------
def test_the_stall_monitor_fires_on_a_plateau_only():
    """The decision rule of ``hessian_reseed``: two windows whose best stationarity did not
    halve, at feasible points, below RESEED_BELOW; halving, infeasible points or points far
    from a solution do not count, and after a stall the windows start afresh."""
    from sqpglide.sqp.solver import RESEED_BELOW, StallMonitor
    m = StallMonitor(3)
    assert not any(m.stalled(s, True) for s in [1e-3, 2e-3, 1.5e-3, 1.2e-3, 1.1e-3])
    assert m.stalled(1.3e-3, True)                      # 1.1e-3 > 0.5 * 1e-3: a plateau
    assert m.seen == []
    halving = StallMonitor(3)
    assert not any(halving.stalled(1e-3 * 0.7 ** k, True) for k in range(12))
    infeasible = StallMonitor(3)
    assert not any(infeasible.stalled(1e-3, k < 3) for k in range(12))
    far = StallMonitor(3)
    assert not any(far.stalled(10 * RESEED_BELOW, True) for k in range(12))


def test_a_reseed_puts_the_finite_difference_element_hessians_at_the_current_point(monkeypatch):
    """When the monitor fires, the partitioned SR1's elements become the finite-difference
    Hessians of the elements at the accepted point (the record says so), and the SQP still
    reaches the known optimum."""
    import sqpglide.sqp.solver as solver
    fired = []

    def once(self, stationarity, feasible):
        fired.append(stationarity)
        return len(fired) == 3
    monkeypatch.setattr(solver.StallMonitor, "stalled", once)
    opts = {"hessian": "partitioned-sr1", "elements": _chained_elements, "hessian_seed": "fd",
            "hessian_reseed": 5, "maxiter": 500}
    snapshots = []

    def keep(intermediate_result):
        snapshots.append(intermediate_result.x)
    r = sg.minimize(_chained, np.full(N_CHAIN, -0.5), jac=_grad, options=opts, callback=keep)
    assert r.success, r.message
    np.testing.assert_allclose(r.x, np.ones(N_CHAIN), atol=1e-4)
    assert [h["reseeded"] for h in r.history].count(True) == 1 and r.history[2]["reseeded"]
    # the matrix right after the reseed: replay to that point and compare with the analytic Hessian
    fired.clear()
    replay = sg.minimize(_chained, np.full(N_CHAIN, -0.5), jac=_grad, options={**opts, "maxiter": 3})
    assert replay.history[2]["reseeded"]
    np.testing.assert_allclose(replay.quasi_newton.raw(), _chained_hessian(snapshots[2]),
                               rtol=1e-3, atol=0.05)


def test_reseed_options_are_validated():
    base = {"hessian": "partitioned-sr1", "elements": _chained_elements}
    with pytest.raises(ValueError, match="hessian_reseed needs hessian_seed 'fd'"):
        sg.minimize(_chained, np.zeros(N_CHAIN), jac=_grad, options={**base, "hessian_reseed": 8})
    with pytest.raises(ValueError, match="hessian_reseed must be an integer of at least 1"):
        sg.minimize(_chained, np.zeros(N_CHAIN), jac=_grad,
                    options={**base, "hessian_seed": "fd", "hessian_reseed": 0})


@pytest.mark.parametrize("kind, init, msg", [
    ("fd", np.eye(N_CHAIN), "hessian 'fd' computes its matrix at every point and takes no hessian_init"),
    ("partitioned-sr1", np.eye(N_CHAIN),
     "hessian 'partitioned-sr1' continues only from an earlier partitioned"),
])
def test_an_option_a_hessian_cannot_honour_is_refused_by_name(kind, init, msg):
    """hessian_init was silently ignored by the fd Hessian and by the partitioned ones for a matrix."""
    opts = {"hessian": kind, "hessian_init": init, "elements": _chained_elements}
    with pytest.raises(ValueError, match=msg):
        sg.minimize(_chained, np.zeros(N_CHAIN), jac=_grad, options=opts)


def test_blocks_are_refused_by_a_hessian_without_blocks():
    with pytest.raises(ValueError, match="blocks are for the block hessians, not for hessian 'bfgs'"):
        sg.minimize(_chain, np.zeros(6), options={"blocks": BLOCKS})


def test_a_partitioned_run_continues_from_an_earlier_one():
    """hessian_init = an earlier result's quasi_newton: the element matrices carry over, so the
    second solve from the first one's end point starts converged."""
    opts = {"hessian": "partitioned-bfgs", "elements": _chained_elements}
    first = sg.minimize(_chained, np.zeros(N_CHAIN), jac=_grad, options=opts)
    assert first.success and first.quasi_newton.learns
    again = sg.minimize(_chained, first.x, jac=_grad, options={**opts, "hessian_init": first.quasi_newton})
    assert again.success and again.nit <= 1
    np.testing.assert_allclose(again.quasi_newton.H[0], first.quasi_newton.H[0])


def test_a_non_finite_update_or_seed_leaves_the_matrix_as_it_was():
    """A gradient difference that overflowed (a flight that blew up at a trial point) must not
    poison an element: the update is skipped, the SQP goes on with a finite matrix."""
    from sqpglide.sqp.hessian import update_block
    H = np.diag([2.0, 3.0])
    for kind in ("bfgs", "sr1"):
        H2, scaled, theta = update_block(H, True, np.array([1.0, 0.5]), np.array([np.inf, 1.0]), kind, 0.2)
        assert np.array_equal(H2, H) and scaled and theta == 1.0
        H3, _, _ = update_block(H, True, np.array([1.0, 0.5]), np.array([1.0, 2.0]), kind, 0.2)
        assert np.all(np.isfinite(H3)) and not np.array_equal(H3, H)
    h = PartitionedQN(N_CHAIN, update="sr1")
    x = np.linspace(0.8, 1.1, N_CHAIN)
    els = _chained_elements(x)
    h.seed(els, [np.full((e.variables.size,) * 2, np.nan) if i == 0 else np.eye(e.variables.size) * 5
                 for i, e in enumerate(els)])
    assert np.all(np.isfinite(h.matrix())) and np.array_equal(h.H[0], np.eye(els[0].variables.size))


def test_a_switch_to_dense_bfgs_needs_the_reseed_and_continues_as_one():
    from sqpglide.sqp.hessian import DenseBFGS, continuation
    from sqpglide.sqp.options import resolve
    with pytest.raises(ValueError, match="hessian_switch needs hessian_reseed"):
        resolve({"hessian_switch": 2})
    with pytest.raises(ValueError, match="hessian_switch"):
        resolve({"hessian": "partitioned-sr1", "hessian_seed": "fd", "hessian_reseed": 8,
                 "hessian_switch": 0})
    dense = DenseBFGS(3)
    opts = continuation(dense)
    assert opts["hessian_init"] is dense and opts["hessian"] == "bfgs"
    assert opts["hessian_seed"] is None and opts["hessian_reseed"] is None and opts["hessian_switch"] is None
    assert continuation(None) == {}
