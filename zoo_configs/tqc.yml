# TQC baseline (sb3-contrib; its defaults: 2 critics x 25 quantiles, 2 dropped per net). Highway envs:
# MultiInputPolicy flattens the padded set (20 slots x 6 + mask + ego, in the env's order) -- no encoder,
# no sorting; nets and Table II values as E-SAC for a like-for-like comparison.
# Pendulum-v1: the zoo's own entry (20k steps, lr 1e-3).
edsac/Highway-v0: &highway
  n_timesteps: !!float 1e6
  policy: MultiInputPolicy
  learning_rate: cos_8e-5_4e-5
  batch_size: 256
  buffer_size: 1000000
  learning_starts: 10000
  gamma: 0.99
  tau: 0.001
  ent_coef: auto
  target_entropy: -2.0
  policy_kwargs: "dict(net_arch=[128, 128, 128, 128, 128], activation_fn=nn.GELU)"

edsac/SumoHighway-v0: *highway

Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  learning_rate: !!float 1e-3
