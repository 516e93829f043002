from sb3_edsac.edsac.edsac import EDSAC
from sb3_edsac.edsac.policies import EDSACPolicy, MultiInputPolicy

__all__ = ["EDSAC", "EDSACPolicy", "MultiInputPolicy"]
