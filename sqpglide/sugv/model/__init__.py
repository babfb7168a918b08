"""SUGV longitudinal flight model: atmosphere (3.33), aerodynamics (3.32, 3.34),
equations of motion (3.26-3.31) and the range state (4.39)."""
from . import params
from .atmosphere import density
from .aero import coefficients, forces, load_factor, load_factor_squared
from .longitudinal import derivatives, state_derivative, flight_path_angle

__all__ = ["params", "density", "coefficients", "forces", "load_factor",
           "load_factor_squared", "derivatives", "state_derivative", "flight_path_angle"]
