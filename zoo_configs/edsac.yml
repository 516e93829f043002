# E-DSAC (M in [1, N]): every observed vehicle through the ESC encoder (arXiv 2109.05540, Sec. V).
# Loaded by `sb3-edsac train --algo edsac ...` when no --conf-file is given.
# Table II: batch 256; Adam with cosine annealing, value and feature 8e-5 -> 4e-5, policy 5e-5 -> 4e-5,
# alpha 1e-4 -> 4e-5; gamma 0.99; update delay m = 2; tau = 0.001; target entropy -2;
# value, policy and feature nets 5 x 128 GELU (the EDSACPolicy default, written out here).
# Not in the paper (our choices): n_timesteps, buffer_size, learning_starts.
# Evaluation protocol of the paper (every 20000 steps, 5 episodes): the sb3-edsac default on edsac/ envs.
# E-DSAC (M = 6) is the `edsac_m6` key (zoo_configs/edsac_m6.yml); the same as this entry with the override
#   -params policy_kwargs:"dict(features_extractor_kwargs=dict(nearest_k=6))"
# Floats are written with a dot (YAML 1.1 reads 1e-3 as a string); schedules are strings cos_<start>_<end>.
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
  variant: v1
  learning_rate: cos_8e-5_4e-5
  critic_learning_rate: cos_8e-5_4e-5
  encoder_learning_rate: cos_8e-5_4e-5
  actor_learning_rate: cos_5e-5_4e-5
  ent_coef_learning_rate: cos_1e-4_4e-5
  batch_size: 256
  buffer_size: 1000000
  learning_starts: 10000
  gamma: 0.99
  tau: 0.001
  policy_delay: 2
  ent_coef: auto
  target_entropy: -2.0
  policy_kwargs: "dict(net_arch=[128, 128, 128, 128, 128], activation_fn=nn.GELU,
    features_extractor_kwargs=dict(net_arch=[128, 128, 128, 128, 128], activation_fn=nn.GELU, pooling='sum'))"

edsac/SumoHighway-v0: *highway

# Pendulum-v1 has no vehicle set: the features extractor is the identity (FlattenExtractor), so this is DSAC-v1
# with Table II rates and nets on a flat state. A sanity/smoke entry, not a paper setting; the zoo's 20k steps.
Pendulum-v1:
  n_timesteps: 20000
  policy: MultiInputPolicy
  variant: v1
  learning_rate: cos_8e-5_4e-5
  actor_learning_rate: cos_5e-5_4e-5
  ent_coef_learning_rate: cos_1e-4_4e-5
  batch_size: 256
  gamma: 0.99
  tau: 0.001
  policy_delay: 2
  target_entropy: -1.0
  policy_kwargs: "dict(net_arch=[128, 128, 128, 128, 128], activation_fn=nn.GELU,
    features_extractor_class=get_class_by_name('stable_baselines3.common.torch_layers.FlattenExtractor'))"
