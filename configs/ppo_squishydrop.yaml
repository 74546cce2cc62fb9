# PPO on SquishyDrop-v0 for agents.train_ppo (RL Zoo's layout, but not a zoo file: RL Zoo's
# own is configs/rl_zoo/ppo.yml). Every key is documented in agents/config.py (TrainConfig,
# PPOArgs, PolicyKwargs); unknown keys are errors.
SquishyDrop-v0:
  policy: MlpPolicy
  n_envs: 16
  n_timesteps: 500000
  normalize: true
  vec_env: native
  device: cpu
  seed: 0
  max_episode_steps: 500
  # PPO arguments
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
    log_std_init: -0.5
  env_kwargs: {}
  eval_freq: 25000
  eval_episodes: 32
  eval_seed: 10000
  checkpoint_freq: 50000
  video_episodes: 3
