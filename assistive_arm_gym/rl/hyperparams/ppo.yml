# PPO hyper-parameters for AssistiveArmReach-v0, in rl-zoo3's format (hyperparams/ppo.yml there).
# training/rl_baseline.py reads them as its defaults (--hyperparams FILE for another file);
# any flag given on the command line wins. How they were chosen: README, "PPO baseline".
AssistiveArmReach-v0:
  n_envs: 32
  n_timesteps: !!float 5e6
  policy: 'MlpPolicy'
  n_steps: 128
  batch_size: 1024
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  normalize: true
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
  env_kwargs:
    obs_mode: 'joints'
