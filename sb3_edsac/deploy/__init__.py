"""The deployable decision module (paper Sec. V: "the feature NN and the policy NN" run on the vehicle's industrial PC).

- :mod:`~sb3_edsac.deploy.dense`: export-friendly copies of the trained set encoders (ESC, U_FP, any dict extractor);
- :mod:`~sb3_edsac.deploy.module`: :func:`build_deployable`, the module ``forward(vehicles, mask, ego) -> physical
  actions`` (encoder + deterministic actor head + SB3's action rescaling) of a trained model;
- :mod:`~sb3_edsac.deploy.writers`: :func:`export_torchscript` and :func:`export_onnx`;
- :mod:`~sb3_edsac.deploy.runner`: :class:`DeployedPolicy`, the one loader of the exported files, and a command line;
  a standalone file that needs only numpy and torch or onnxruntime (copy it to the target machine).

Parity checks against ``model.predict``, the env rollouts they use and the ``sb3-edsac export`` command are in the
harness (:mod:`sb3_edsac.harness.export`); this package imports neither the harness nor the envs.
"""

from sb3_edsac.deploy.dense import canonical_ranks
from sb3_edsac.deploy.module import OBS_KEYS, DeployablePolicy, build_deployable
from sb3_edsac.deploy.runner import DeployedPolicy
from sb3_edsac.deploy.writers import export_onnx, export_torchscript

__all__ = [
    "OBS_KEYS",
    "DeployablePolicy",
    "DeployedPolicy",
    "build_deployable",
    "canonical_ranks",
    "export_onnx",
    "export_torchscript",
]
