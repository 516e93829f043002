# E-SAC (arXiv 2109.05540, Appendix "Extension"): SB3's SAC with the ESC encoder through policy_kwargs
# (sb3_edsac.presets.ESAC: feature, actor and critic nets 5 x 128 GELU). The preset's default encoder rule is the
# paper's: one encoder trained by the critic loss only, read detached by the actor (policy_kwargs encoder_training).
# Table II values where they apply; SB3's SAC has one learning_rate for every optimizer (value/feature rate used).
# reward_scale (not in the paper; the DSAC authors' practice): the critic learns 0.01 x the paper's rewards, so a
# failure is -50 and a good step +0.3..+0.7 (see BENCHMARKS.md, learning benchmark); logged returns stay raw.
# n_steps: 5 (not in the paper, whose targets are one-step): 5-step returns on the set observations
# (sb3_edsac.buffers.NStepDictReplayBuffer). Learning benchmark, E-DSAC, 4 seeds x 100k env steps: mean return over
# 80-100k 13.3k +- 5.3k vs 9.6k +- 2.3k one-step (3 seeds clearly better, 1 worse), and the only policies that change
# lanes in the behaviour protocol (BENCHMARKS.md). The same for every algorithm.
edsac/Highway-v0: &highway
  n_timesteps: !!float 1e6
  policy: MultiInputPolicy
  reward_scale: 0.01
  n_steps: 5
  learning_rate: cos_8e-5_4e-5
  batch_size: 256
  buffer_size: 1000000
  learning_starts: 10000
  gamma: 0.99
  tau: 0.001
  ent_coef: auto
  target_entropy: -2.0

edsac/SumoHighway-v0: *highway

# No vehicle set on Pendulum: FlattenExtractor replaces ESC, i.e. SAC with the paper's 5 x 128 GELU nets.
Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  learning_rate: !!float 1e-3
  policy_kwargs: "dict(features_extractor_class=get_class_by_name('stable_baselines3.common.torch_layers.FlattenExtractor'))"
