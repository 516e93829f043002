"""E-DSAC's policy: DSAC's actor/critics over the ESC encoder, one encoder shared and trained by the critic loss.

Paper (arXiv 2109.05540) Sec. III-B: the feature NN h (parameters phi) is updated with the value (critic) loss,
eq. of the encoder gradient, while the policy update treats ``s = U_ESC(O; phi)`` as fixed. Target networks exist for
the value net, the feature net and the policy (theta', phi', omega'), all Polyak-averaged with tau.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sb3_edsac.dsac.policies import DSACPolicy
from sb3_edsac.encoders import ESCExtractor
from sb3_edsac.encoders.esc import PAPER_NET_ARCH

if TYPE_CHECKING:
    from typing_extensions import Unpack

    from sb3_edsac.dsac.policies import PolicyArgs

__all__ = ["PAPER_NET_ARCH", "EDSACPolicy", "MultiInputPolicy"]


class EDSACPolicy(DSACPolicy):
    """:class:`~sb3_edsac.dsac.policies.DSACPolicy` with the paper's defaults for set observations.

    Defaults: ``features_extractor_class=ESCExtractor`` (sum pooling, feature net 5 x 128 GELU, encoding size
    ``N_max * d1 + 1``), ``share_features_extractor=True`` (one critic-trained encoder, detached in the actor),
    ``net_arch=list(PAPER_NET_ARCH)`` (5 x 128) for actor and critic. Every keyword of ``DSACPolicy`` is accepted and
    overrides these.

    With ``share_features_extractor=False`` actor and critic each own an ESC encoder, each trained by its own loss
    (the SB3 convention); this is not the paper's training rule.

    :param args: positional arguments of :class:`~sb3_edsac.dsac.policies.DSACPolicy`
    :param net_arch: actor and critic hidden sizes (default: the paper's 5 x 128)
    :param features_extractor_class: the set encoder (default :class:`~sb3_edsac.encoders.ESCExtractor`)
    :param share_features_extractor: one encoder trained by the critic loss (default, the paper's rule)
    :param kwargs: other keyword arguments of :class:`~sb3_edsac.dsac.policies.DSACPolicy`
    """

    def __init__(
        self,
        *args: Unpack[PolicyArgs],
        net_arch: list[int] | dict[str, list[int]] | None = None,
        features_extractor_class: type[BaseFeaturesExtractor] = ESCExtractor,
        share_features_extractor: bool = True,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            *args,
            net_arch=list(PAPER_NET_ARCH) if net_arch is None else net_arch,
            features_extractor_class=features_extractor_class,
            share_features_extractor=share_features_extractor,
            **kwargs,
        )


MultiInputPolicy = EDSACPolicy
