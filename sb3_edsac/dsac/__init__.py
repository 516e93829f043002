from sb3_edsac.dsac.dsac import DSAC, VARIANTS
from sb3_edsac.dsac.policies import CnnPolicy, DSACPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["DSAC", "VARIANTS", "CnnPolicy", "DSACPolicy", "MlpPolicy", "MultiInputPolicy"]
