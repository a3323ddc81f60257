env_id: ODQuad-Hover-v0
action_mode: residual
env_overrides:
  reward_position_scale: 0.01
  reward_attitude_scale_deg: 1.0
  reward_joint_scale_deg: 1.0
  model_mismatch:
    enabled: true
    probability: 0.6
    rotor_time_constant: [0.01, 0.05]
    mocap_latency: [0.0, 0.035]
    thrust_gain: [0.85, 1.15]
  fault_rotor_probability: 0.25
  residual_deadband: 0.1
  reward_action_size_weight: 2.0
max_episode_steps: null
seed: 2
total_timesteps: 300000
n_envs: 16
vec_env: batched
torch_threads: 1
device: cpu
verbose: 0
normalize: {obs: true, reward: true, clip_obs: 10.0, clip_reward: 10.0}
eval: {freq: 100000, episodes: 2, deterministic: true, seed: 10000}
checkpoint_freq: 100000
checkpoint_minutes: 5.0
comparison: {episodes: 10, seed: 1000}
policy: MlpPolicy
learning_rate: {type: linear, initial: 0.0003, final: 0.0}
n_steps: 128
batch_size: 256
n_epochs: 10
gamma: 0.99
gae_lambda: 0.95
clip_range: 0.2
clip_range_vf: null
normalize_advantage: true
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
use_sde: false
sde_sample_freq: -1
target_kl: null
policy_kwargs:
  net_arch:
    pi: [64, 64]
    vf: [64, 64]
  activation_fn: tanh
  log_std_init: -2.0
  ortho_init: true
policy_init: {action_net_gain: 0.001, action_net_bias: zero}
algorithm: ppo
sac: null
behaviour_cloning: null
