"""Range guidance (thesis Ch. 5): guidance command (5.8-5.10), IA-SMC (5.14-5.25), PID-SMC (5.33),
closed-loop simulation and the metrics (5.34-5.35)."""
from .closed_loop import GuidanceResult, ControllerConfig, glide_path_angle, simulate_guidance

__all__ = ["GuidanceResult", "ControllerConfig", "glide_path_angle", "simulate_guidance"]
