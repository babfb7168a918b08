"""Hessian choices of the SQP: dense BFGS, block-diagonal BFGS and SR1 over given blocks."""
import numpy as np
import pytest

import sqpglide as sg
from sqpglide.sqp.hessian import BlockBFGS, check_blocks, make_hessian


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
        h.update(s, y)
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
    with pytest.raises(ValueError, match="unknown hessian"):
        sg.minimize(_chain, np.zeros(2), options={"hessian": "newton"})
    with pytest.raises(ValueError, match="hessian_init"):
        make_hessian("bfgs", 3, init=np.eye(2))
