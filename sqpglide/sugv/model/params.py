"""Layout of the flat parameter vector shared by the jitted model kernels.

The kernels take one ``float64`` array ``p`` instead of an object so that the
same functions compile under numba and run on numpy arrays.  Build it with
:meth:`sqpglide.sugv.vehicle.Airframe.parameter_vector`.
"""
MASS, IY, S, CBAR, CL_ALPHA, CL_Q, CL_DE, CD_DE, K, CD0, CM_ALPHA, CM_Q, CM_DE, G = range(14)
N_PARAMS = 14
NAMES = ("mass", "Iy", "S", "cbar", "CL_alpha", "CL_Q", "CL_de", "CD_de", "k", "CD0",
         "CM_alpha", "CM_Q", "CM_de", "g")

# state vector order (V, alpha, Q, theta, R, h, aleph)
V, ALPHA, QRATE, THETA, R, H, ALEPH = range(7)
N_STATES = 7
STATE_NAMES = ("V", "alpha", "Q", "theta", "R", "h", "aleph")
