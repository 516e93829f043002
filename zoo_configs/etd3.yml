# E-TD3 (arXiv 2109.05540, Appendix "Extension"): SB3's TD3 with the ESC encoder through policy_kwargs
# (sb3_edsac.presets.ETD3, nets 5 x 128 GELU). Table II values where they apply (batch, rate, gamma, tau, delay 2).
# The preset's default encoder rule is the paper's: one encoder trained by the critic loss only, read detached by the
# actor, one target encoder for target actor and target critic averaged once per target update (encoder_training).
# Exploration noise is not given in the paper: Gaussian, std 0.1 in action units (our choice).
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
  policy_delay: 2
  noise_type: normal
  noise_std: 0.1

edsac/SumoHighway-v0: *highway

# No vehicle set on Pendulum: FlattenExtractor replaces ESC; the zoo's TD3 Pendulum settings otherwise.
Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 10000
  noise_type: normal
  noise_std: 0.1
  learning_rate: !!float 1e-3
  policy_kwargs: "dict(features_extractor_class=get_class_by_name('stable_baselines3.common.torch_layers.FlattenExtractor'))"
