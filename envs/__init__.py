"""edsac_envs: the E-DSAC paper's four-lane highway task (Duan et al., arXiv 2109.05540, Sec. IV).

Importing the package registers the gymnasium ids (string entry points, so nothing heavy is imported here).
"""

from gymnasium.envs.registration import register, registry

__all__: list[str] = []

_IDS = {
    "edsac/Highway-v0": "edsac_envs.highway_env:EDSACHighwayEnv",
    "edsac/SumoHighway-v0": "edsac_envs.sumo_env:SumoHighwayEnv",
}
for _id, _entry in _IDS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry)
