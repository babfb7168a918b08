"""sqpglide: range-maximizing trajectory optimization of a subsonic unpowered
gliding vehicle (SUGV) by SQP, control vector parameterization and collocation."""
from .errors import InputError, Status
from .sqp import minimize
from .ocp import OCP, BoundaryConstraint, Derivatives, InteriorConstraint, PathConstraint
from .cvp.options import CVPOptions
from .cvp.solve import CVPResult, solve_cvp
from .collocation.options import CollocationOptions
from .collocation.solve import CollocationResult, solve_collocation
from .ocp.result import Result
from .plots import plot_result, plot_sqp_history
from .sqp.options import SQPOptions

__version__ = "0.1.0"

#: the glider's names, loaded on first use (their module compiles the flight model with numba,
#: which a solve of another problem does not need)
_GLIDER = {"Airframe": "vehicle", "Scenario": "vehicle", "get_airframe": "vehicle", "get_scenario": "vehicle",
           "load_airframe": "vehicle", "load_scenario": "vehicle", "shipped_airframes": "vehicle",
           "Trajectory": "simulate", "simulate": "simulate", "simulate_batch": "simulate"}


def __getattr__(name: str):
    if name in _GLIDER:
        import importlib
        value = getattr(importlib.import_module(f".sugv.{_GLIDER[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sqpglide' has no attribute {name!r}")

__all__ = ["Airframe", "Scenario", "get_airframe", "get_scenario", "load_airframe",
           "load_scenario", "shipped_airframes", "Trajectory", "simulate", "simulate_batch",
           "InputError", "Status", "minimize", "OCP", "PathConstraint", "BoundaryConstraint",
           "InteriorConstraint", "Derivatives",
           "solve_cvp",
           "solve_collocation", "plot_sqp_history", "plot_result", "Result", "CVPResult", "CollocationResult",
           "SQPOptions", "CVPOptions", "CollocationOptions", "__version__"]
