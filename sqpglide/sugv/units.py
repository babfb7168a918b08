"""Units at the edges: the package works in SI units and radians; degrees appear only in inputs
and outputs named ``_deg``, converted with :data:`DEG` (radians per degree)."""
import math

#: radians per degree
DEG = math.pi / 180.0
