"""sb3-edsac: Encoding Distributional Soft Actor-Critic (Duan et al., arXiv 2109.05540) for Stable-Baselines3."""

from sb3_edsac.dsac import DSAC
from sb3_edsac.schedules import cosine_schedule

__version__ = "0.1.0"
__all__ = ["DSAC", "cosine_schedule"]
