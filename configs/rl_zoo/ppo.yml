# RL Zoo's hyperparameter file for SquishyDrop-v0 (rl_zoo3, in its own format: the zoo
# passes every key it does not know itself to PPO). The same settings as
# configs/ppo_squishydrop.yaml, which is for agents.train_ppo and its own checks:
#   python -m rl_zoo3.train --algo ppo --env SquishyDrop-v0 --gym-packages squishy_env \
#       -conf configs/rl_zoo/ppo.yml
# The zoo steps one single env per world (DummyVecEnv), not the native vector env, and
# chooses the device itself: give no `device` key here.
SquishyDrop-v0:
  policy: MlpPolicy
  n_envs: 16
  n_timesteps: 500000
  normalize: true
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-0.5)"
