# rl-zoo3 hyperparameters for the AGV envs (PPO), from envs/rl/config.py's TrainConfig defaults.
#
#   pip install rl_zoo3
#   python -m rl_zoo3.train --algo ppo --env AGVGrid-v0 --gym-packages envs \
#       --conf-file envs/rl/hyperparams/ppo.yml --seed 0
#
# Episode length: set it with the env's own `time_limit` (env_kwargs below), never with an outer
# TimeLimit in `env_wrapper`: rl-zoo3 puts `env_wrapper` wrappers outside its Monitor, so Monitor never
# sees their truncation and the EvalCallback's evaluate_policy waits forever for an episode to end.
# The ids are registered with max_episode_steps = time_limit / (physics_dt * frame_skip) = 1000 steps
# (100 s); a time_limit above 100 s through gym.make also needs max_episode_steps (the env warns).
# Use torch with one thread on 2-core machines (several times faster than two).

AGVGrid-v0: &agv-ppo
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 128
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  normalize: true
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=0.0)"
  env_kwargs:
    time_limit: 60.0
    terminate_on_collision: true
    reward_weights:
      collision: -2.0

AGVGridRandom-v0:
  <<: *agv-ppo
  env_kwargs:
    time_limit: 60.0
    terminate_on_collision: true
    start: random
    goal: random
    reward_weights:
      collision: -2.0

AGVGridGoal-v0:
  <<: *agv-ppo
  env_kwargs:
    time_limit: 60.0
    terminate_on_collision: true
    reward_weights:
      collision: -2.0
