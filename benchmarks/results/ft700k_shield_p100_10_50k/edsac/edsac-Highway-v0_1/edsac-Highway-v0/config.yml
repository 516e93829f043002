!!python/object/apply:collections.OrderedDict
- - - actor_learning_rate
    - 5.0e-05
  - - batch_size
    - 256
  - - buffer_size
    - 50001
  - - critic_learning_rate
    - 8.0e-05
  - - ent_coef
    - auto
  - - ent_coef_learning_rate
    - 0.0001
  - - env_wrapper
    - edsac_envs.shielded_env.ShieldedEnv:
        penalties:
          acc: 10.0
          steer: 100.0
  - - gamma
    - 0.99
  - - gradient_steps
    - 1
  - - learning_rate
    - 8.0e-05
  - - learning_starts
    - 2000
  - - n_steps
    - 5
  - - n_timesteps
    - 100000
  - - policy
    - MultiInputPolicy
  - - policy_delay
    - 2
  - - policy_kwargs
    - dict(net_arch=[128, 128, 128, 128, 128], activation_fn=nn.GELU, features_extractor_kwargs=dict(net_arch=[128,
      128, 128, 128, 128], activation_fn=nn.GELU, pooling='sum'))
  - - reward_scale
    - 0.01
  - - target_entropy
    - -1.0
  - - tau
    - 0.005
  - - train_freq
    - 4
  - - variant
    - v1
  - - warmup_steps
    - 2000
