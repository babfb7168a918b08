"""sqpglide: range-maximizing trajectory optimization of a subsonic unpowered
gliding vehicle (SUGV) by SQP, control vector parameterization and collocation."""
from .sugv.vehicle import (Airframe, Scenario, get_airframe, get_scenario, load_airframe,
                           load_scenario, shipped_airframes)
from .sugv.simulate import Trajectory, simulate, simulate_batch
from .errors import InputError, Status
from .sqp import minimize
from .ocp import OCP, BoundaryConstraint, PathConstraint
from .cvp.solve import solve_cvp
from .collocation.solve import solve_collocation
from .sqp.plotting import plot_sqp_history

__version__ = "0.1.0"

__all__ = ["Airframe", "Scenario", "get_airframe", "get_scenario", "load_airframe",
           "load_scenario", "shipped_airframes", "Trajectory", "simulate", "simulate_batch",
           "InputError", "Status", "minimize", "OCP", "PathConstraint", "BoundaryConstraint", "solve_cvp",
           "solve_collocation", "plot_sqp_history", "__version__"]
