"""Hand-written SQP (Appendix A.1): :func:`minimize`, a drop-in for scipy's SLSQP."""
from .options import DEFAULTS, SQPOptions
from .solver import STATUS, minimize

__all__ = ["minimize", "DEFAULTS", "SQPOptions", "STATUS"]
