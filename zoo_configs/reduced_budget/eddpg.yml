# E-DDPG (the paper appendix's encoding version: the encoder trained by the critic loss) at the reduced budget:
# the settings of zoo_configs/reduced_budget/edsac.yml (see its comments) where E-DDPG has them; one constant rate.
# Exploration: Gaussian noise of std 0.1 in action half-range units (the learning benchmark's).
# The study's encoding-version runs so far used one-step targets: add -params n_steps:1 to repeat them.
#   sb3-edsac train --algo eddpg --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/eddpg.yml \
#     --seed 0 --fixed-seed-eval 5000
edsac/Highway-v0: &highway
  n_timesteps: 100000
  policy: MultiInputPolicy
  reward_scale: 0.01
  n_steps: 5
  learning_rate: 0.0003
  batch_size: 256
  buffer_size: 200000
  learning_starts: 2000
  train_freq: 4
  gradient_steps: 1
  gamma: 0.99
  tau: 0.005
  noise_type: normal
  noise_std: 0.1

edsac/SumoHighway-v0: *highway
