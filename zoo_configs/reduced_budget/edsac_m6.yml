# E-DSAC (M = 6: the 6 nearest observed vehicles through the ESC encoder) at the reduced budget: every setting as
# zoo_configs/reduced_budget/edsac.yml (see its comments), the encoder's nearest_k = 6 added.
#   sb3-edsac train --algo edsac_m6 --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac_m6.yml \
#     --seed 0 --fixed-seed-eval 5000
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
    features_extractor_kwargs=dict(net_arch=[128, 128, 128, 128, 128], activation_fn=nn.GELU, pooling='sum',
    nearest_k=6, row_scale=[50.0, 3.75, 10.0, 0.1, 10.0, 2.5]))"

edsac/SumoHighway-v0: *highway
