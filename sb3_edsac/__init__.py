"""sb3-edsac: Encoding Distributional Soft Actor-Critic (Duan et al., arXiv 2109.05540) for Stable-Baselines3.

- :class:`DSAC`: DSAC-v1 and DSAC-T; :class:`EDSAC`: DSAC over the critic-trained ESC set encoder.
- :class:`ESCExtractor`, :class:`FixedPermutationExtractor`: the paper's two state representations.
- :class:`ESAC`, :class:`ETD3`, :class:`EDDPG`: SB3's SAC, TD3, DDPG with the ESC encoder, trained by the critic loss
  as in E-DSAC by default (``encoder_training``; :mod:`sb3_edsac.preset_policies`).
"""

from sb3_edsac.dsac import DSAC
from sb3_edsac.edsac import EDSAC
from sb3_edsac.encoders import ESCExtractor, FixedPermutationExtractor
from sb3_edsac.presets import EDDPG, ESAC, ETD3, esc_policy_kwargs
from sb3_edsac.schedules import cosine_schedule
from sb3_edsac.wrappers import PadSequence

__version__ = "0.1.0"
__all__ = [
    "DSAC",
    "EDDPG",
    "EDSAC",
    "ESAC",
    "ETD3",
    "ESCExtractor",
    "FixedPermutationExtractor",
    "PadSequence",
    "cosine_schedule",
    "esc_policy_kwargs",
]
