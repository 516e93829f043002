# E-DSAC (M in [1, N]) at a reduced budget: the settings of the learning benchmark (BENCHMARKS.md) for 100k env steps
# on one CPU core (~15-25 min) instead of the paper's ~1e6 updates. Give this file explicitly:
#   sb3-edsac train --algo edsac --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac.yml \
#     --seed 0 --fixed-seed-eval 5000
# Table II where it is kept: batch 256, gamma 0.99, update delay m = 2, target entropy -2, 5 x 128 GELU nets.
# Changed from Table II for this budget (zoo_configs/edsac.yml has the paper's): constant rates 3e-4 for every
# optimizer (Table II's annealed 8e-5 / 5e-5 -> 4e-5 leave the policy in the slow-safe phase at 25k env steps),
# tau 0.005 (Table II 0.001), learning_starts 2000, train_freq 4 (4 env steps per gradient step: 25k updates;
# one per env step was measured worse at the same env steps and at the same updates, BENCHMARKS.md).
# Not in the paper: reward_scale 0.01 (the critic learns 0.01 x the paper's rewards), 5-step returns.
# The bundled checkpoint models/edsac_highway/ was trained with this file plus command-line options that are not in
# the paper (a rule driver for the warm-up and the driver-guidance term, target entropy -1; the command is in its
# MODEL_CARD.md). They stay out of this file so that it trains the paper's method; BENCHMARKS.md measures both.
# benchmarks/learning.py builds the same model (a test checks that the two agree).
edsac/Highway-v0: &highway
  n_timesteps: 100000
  policy: MultiInputPolicy
  reward_scale: 0.01
  n_steps: 5
  variant: v1
  learning_rate: 0.0003
  critic_learning_rate: 0.0003
  actor_learning_rate: 0.0003
  ent_coef_learning_rate: 0.0003
  batch_size: 256
  buffer_size: 200000
  learning_starts: 2000
  train_freq: 4
  gradient_steps: 1
  gamma: 0.99
  tau: 0.005
  policy_delay: 2
  ent_coef: auto
  target_entropy: -2.0
  policy_kwargs: "dict(net_arch=[128, 128, 128, 128, 128], activation_fn=nn.GELU,
    features_extractor_kwargs=dict(net_arch=[128, 128, 128, 128, 128], activation_fn=nn.GELU, pooling='sum'))"

edsac/SumoHighway-v0: *highway
