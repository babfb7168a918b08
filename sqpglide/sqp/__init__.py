"""Hand-written SQP (Appendix A.1): :func:`minimize`, a drop-in for scipy's SLSQP."""
from .solver import DEFAULTS, STATUS, minimize

__all__ = ["minimize", "DEFAULTS", "STATUS"]
