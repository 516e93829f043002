"""Driving-behaviour evaluation of the E-DSAC paper (Sec. IV-D, Figs. 5-9; Sec. V, Fig. 11) for any policy.

- :func:`evaluate_policy_protocol` / :class:`EvalConfig`: fixed-seed episodes (default 100 x 100 s from the rightmost
  lane) of an SB3 model, a saved zip, the env's rule-based driver or a random policy, on ``edsac/Highway-v0`` or
  ``edsac/SumoHighway-v0``; per-episode metrics (:func:`episode_metrics`) and lane-change events.
- :class:`SteeringDisturbance` / :class:`DisturbanceConfig` / :func:`disturbance_metrics`: the paper's Experiment 2.
- :mod:`~sb3_edsac.harness.evaluation.report` (CSV + Markdown), :mod:`~sb3_edsac.harness.evaluation.plots` (figures),
  :mod:`~sb3_edsac.harness.evaluation.video` (GIF / MP4), :mod:`~sb3_edsac.harness.evaluation.cli` (``sb3-edsac evaluate``).
"""

from sb3_edsac.harness.evaluation.disturbance import SteeringDisturbance, disturbance_metrics
from sb3_edsac.harness.evaluation.loading import detect_algo, load_model
from sb3_edsac.harness.evaluation.metrics import EpisodeTrace, episode_metrics, lane_change_events, lane_change_steps
from sb3_edsac.harness.evaluation.policies import RandomPolicy, make_policy
from sb3_edsac.harness.evaluation.protocol import (
    DisturbanceConfig,
    EvalConfig,
    EvaluationResult,
    evaluate_policy_protocol,
    run_episode,
)

__all__ = [
    "DisturbanceConfig",
    "EpisodeTrace",
    "EvalConfig",
    "EvaluationResult",
    "RandomPolicy",
    "SteeringDisturbance",
    "detect_algo",
    "disturbance_metrics",
    "episode_metrics",
    "evaluate_policy_protocol",
    "lane_change_events",
    "lane_change_steps",
    "load_model",
    "make_policy",
    "run_episode",
]
