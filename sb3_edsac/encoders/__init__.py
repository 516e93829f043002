"""Set-observation features extractors: ESC (E-DSAC, paper Sec. III-A) and the fixed-permutation state U_FP (DSAC)."""

from sb3_edsac.encoders.esc import ESCExtractor, InjectivityWarning, feature_net
from sb3_edsac.encoders.fixed_permutation import DEFAULT_VIRTUAL_DISTANCE, FixedPermutationExtractor, default_virtual_vehicle
from sb3_edsac.encoders.sets import SetSpaceInfo, canonical_order, check_set_space

__all__ = [
    "DEFAULT_VIRTUAL_DISTANCE",
    "ESCExtractor",
    "FixedPermutationExtractor",
    "InjectivityWarning",
    "SetSpaceInfo",
    "canonical_order",
    "check_set_space",
    "default_virtual_vehicle",
    "feature_net",
]
