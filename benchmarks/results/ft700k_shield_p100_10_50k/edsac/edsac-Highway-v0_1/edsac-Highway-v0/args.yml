!!python/object/apply:collections.OrderedDict
- - - algo
    - edsac
  - - conf_file
    - zoo_configs/reduced_budget/edsac.yml
  - - device
    - auto
  - - env
    - edsac/Highway-v0
  - - env_kwargs
    - null
  - - eval_env_kwargs
    - null
  - - eval_episodes
    - 5
  - - eval_freq
    - 20000
  - - gym_packages
    - - edsac_envs
  - - hyperparams
    - actor_learning_rate: 5.0e-05
      buffer_size: 50001
      critic_learning_rate: 8.0e-05
      ent_coef_learning_rate: 0.0001
      env_wrapper:
        edsac_envs.shielded_env.ShieldedEnv:
          penalties:
            acc: 10.0
            steer: 100.0
      learning_rate: 8.0e-05
      target_entropy: -1.0
      warmup_steps: 2000
  - - log_folder
    - /work/exp31/runs39/ft700k_shield_p100_10_50k
  - - log_interval
    - -1
  - - max_total_trials
    - null
  - - n_eval_envs
    - 1
  - - n_evaluations
    - null
  - - n_jobs
    - 1
  - - n_startup_trials
    - 10
  - - n_timesteps
    - 50000
  - - n_trials
    - 500
  - - no_optim_plots
    - false
  - - num_threads
    - -1
  - - optimization_log_path
    - null
  - - optimize_hyperparameters
    - false
  - - progress
    - false
  - - pruner
    - median
  - - sampler
    - tpe
  - - save_freq
    - 25000
  - - save_replay_buffer
    - false
  - - seed
    - 0
  - - storage
    - null
  - - study_name
    - null
  - - tensorboard_log
    - ''
  - - track
    - false
  - - trained_agent
    - /work/main/studies/paper_reproduction/candidates/ft_lr_700k_s0/model.zip
  - - trial_id
    - null
  - - truncate_last_trajectory
    - true
  - - uuid
    - false
  - - vec_env
    - dummy
  - - verbose
    - 0
  - - wandb_entity
    - null
  - - wandb_group
    - null
  - - wandb_project_name
    - sb3
  - - wandb_tags
    - []
