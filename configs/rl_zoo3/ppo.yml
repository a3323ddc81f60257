# PPO hyperparameters for rl-zoo3 (`python -m rl_zoo3.train -conf configs/rl_zoo3/ppo.yml`), in its format:
# one entry per env id, schedules as "lin_<initial>", VecNormalize as `normalize`, env keyword arguments as
# `env_kwargs` (action_mode and configs/env/<task>.yaml keys).
#
# Each entry is the rl-zoo3 spelling of one of our training configs, named in its comment; tests/test_packaging.py
# checks the values against that config, so change both together. What rl-zoo3 cannot express is left out:
# - policy_init (train.py shrinks the final action layer to gain 0.001 so a residual policy starts at the analytic
#   controller); rl-zoo3 keeps SB3's orthogonal init, gain 0.01: a mean residual of ~1e-2 at the start;
# - eval/checkpoint/comparison settings: rl-zoo3's own flags (--eval-freq, --save-freq, -f for the log folder).
#
#   python -m rl_zoo3.train --algo ppo --env ODQuad-GraspTransport-v0 --gym-packages odquad_gym \
#       -conf configs/rl_zoo3/ppo.yml -f runs/rl_zoo3

ODQuad-GraspTransport-v0:        # configs/ppo_residual_grasp.yaml
  env_kwargs:
    action_mode: residual
    reward_position_scale: 0.01    # m (env default 0.1): the controller's errors are mm
    reward_attitude_scale_deg: 1.0 # deg (env default 5)
    reward_joint_scale_deg: 1.0    # deg (env default 5)
  n_envs: 16
  n_timesteps: !!float 2e5
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  policy: MlpPolicy
  learning_rate: lin_3e-4
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  normalize_advantage: true
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: false
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-2.0, ortho_init=True)"

ODQuad-Track-v0:                 # configs/ppo_residual_track.yaml
  env_kwargs:
    action_mode: residual
    reward_position_scale: 0.01
    reward_attitude_scale_deg: 1.0
    reward_joint_scale_deg: 1.0
  n_envs: 16
  n_timesteps: !!float 5e5
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  policy: MlpPolicy
  learning_rate: lin_3e-4
  n_steps: 128
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  normalize_advantage: true
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: false
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-2.0, ortho_init=True)"

ODQuad-Hover-v0:                 # configs/ppo_residual_hover.yaml (the smoke config: 1 s episodes)
  env_kwargs:
    action_mode: residual
    episode_duration: 1.0          # s
  n_envs: 8
  n_timesteps: 2048
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  policy: MlpPolicy
  learning_rate: !!float 3e-4
  n_steps: 32
  batch_size: 64
  n_epochs: 4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  normalize_advantage: true
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: false
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-1.0, ortho_init=True)"
