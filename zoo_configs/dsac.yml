# DSAC (arXiv 2109.05540, Sec. V): on the highway envs this is the paper's baseline "DSAC", i.e. DSAC-v1 on the
# fixed-permutation state U_FP (the 6 nearest vehicles sorted by increasing distance, flattened, then x_else),
# with Table II values (see edsac.yml). row_scale = edsac_envs.core.VEHICLE_SCALE (the env's divisors; a test checks
# they agree) so U_FP sorts by metres and its virtual vehicle sits 100 m ahead.
# Plain DSAC on the padded set (all 20 slots + mask + ego flattened, order as the env emits it) is the override
#   -params policy_kwargs:"dict(net_arch=[128, 128, 128, 128, 128], activation_fn=nn.GELU)"
# Pendulum-v1: plain DSAC-T with the zoo's SAC settings (20k steps, lr 1e-3), as benchmarks/pendulum.py.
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
    features_extractor_class=get_class_by_name('sb3_edsac.encoders.FixedPermutationExtractor'),
    features_extractor_kwargs=dict(k=6, row_scale=[50.0, 3.75, 10.0, 0.1, 10.0, 2.5]))"

edsac/SumoHighway-v0: *highway

Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  variant: t
  learning_rate: !!float 1e-3
