"""sqpglide: range-maximizing trajectory optimization of a subsonic unpowered
gliding vehicle (SUGV) by SQP, control vector parameterization and collocation."""
from .sugv.vehicle import (Airframe, Scenario, get_airframe, get_scenario, load_airframe,
                           load_scenario, shipped_airframes)
from .sugv.simulate import Trajectory, simulate, simulate_batch
from .errors import InputError, Status
from .sqp import minimize
from .ocp import OCP, BoundaryConstraint, PathConstraint
from .cvp.options import CVPOptions
from .cvp.solve import CVPResult, solve_cvp
from .collocation.options import CollocationOptions
from .collocation.solve import CollocationResult, solve_collocation
from .ocp.result import Result
from .plots import plot_result, plot_sqp_history
from .sqp.options import SQPOptions

__version__ = "0.1.0"

__all__ = ["Airframe", "Scenario", "get_airframe", "get_scenario", "load_airframe",
           "load_scenario", "shipped_airframes", "Trajectory", "simulate", "simulate_batch",
           "InputError", "Status", "minimize", "OCP", "PathConstraint", "BoundaryConstraint", "solve_cvp",
           "solve_collocation", "plot_sqp_history", "plot_result", "Result", "CVPResult", "CollocationResult",
           "SQPOptions", "CVPOptions", "CollocationOptions", "__version__"]
