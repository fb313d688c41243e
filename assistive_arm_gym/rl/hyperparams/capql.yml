# CAPQL hyper-parameters for AssistiveArmReach-v0 (training/rl_baseline.py --algo capql), in
# rl-zoo3's layout. morl-baselines 1.3's defaults except a smaller network ([64, 64], for more
# updates per second on a CPU) and the PPO baseline's gamma and obs mode.
# How they were chosen and what they reach: README, "The multi-objective RL peer".
AssistiveArmReach-v0:
  n_timesteps: !!float 5e6
  learning_rate: !!float 3e-4
  gamma: 0.98
  batch_size: 128
  buffer_size: 1000000
  learning_starts: 1000
  tau: 0.005
  alpha: 0.2
  gradient_updates: 1
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    obs_mode: 'joints'
