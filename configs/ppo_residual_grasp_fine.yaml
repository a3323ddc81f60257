# PPO, residual actions on ODQuad-GraspTransport-v0 with a finer residual: 3 % of the actuator
# range instead of 10 %, a smaller learning rate and larger rollouts. Otherwise as
# ppo_residual_grasp.yaml (the default of `python train.py`).
# rl-zoo style: one flat mapping, every key explicit (agents/config.py validates it: an
# unknown key or a bad value is a ValueError naming the key). Steps are env (policy) steps
# at 50 Hz, summed over the n_envs envs. 1M steps = 465 episodes of 43 s, about 20 min
# at the 2-core CPU's ~900 PPO steps/s.
# --- environment
env_id: ODQuad-GraspTransport-v0
action_mode: residual            # residual: action 0 = the analytic controller (action_net starts near 0)
env_overrides:                   # configs/env/grasp_transport.yaml keys: a sharper tracking reward; errors are mm, not dm
  reward_position_scale: 0.01    # m (env default 0.1)
  reward_attitude_scale_deg: 1.0 # deg (env default 5)
  reward_joint_scale_deg: 1.0    # deg (env default 5)
  residual_scale: 0.03           # action 1 = 0.36 N per rotor, 0.21 N m per servo (env default 0.1)
max_episode_steps: null          # null: the registry's (2150); set it when env_overrides lengthen episodes
# --- run
seed: 0
total_timesteps: 1000000         # overall target of the run (also the target of --resume)
n_envs: 16
vec_env: batched                 # batched: one compiled call steps every env (odquad_gym.vector); dummy | subproc: SB3's
torch_threads: 1                 # torch.set_num_threads in the trainer; null keeps torch's default
device: cpu                      # cpu | auto | cuda (a 64x64 MLP is faster on the CPU)
verbose: 0                       # SB3 verbosity 0 | 1 | 2
normalize:                       # VecNormalize
  obs: true                      # running mean/std of the observation (saved in vecnormalize.pkl)
  reward: true                   # scale rewards by the running std of the discounted return (training only)
  clip_obs: 10.0
  clip_reward: 10.0
eval:                            # EvalCallback on a separate env, training statistics copied in
  freq: 50000                    # total env steps between evaluations (0 = off)
  episodes: 2                    # the same episodes every time (seeds from eval.seed)
  deterministic: true
  seed: 10000
checkpoint_freq: 50000           # total env steps between checkpoints (model + stats; 0 = off)
checkpoint_minutes: 5.0          # wall-clock minutes between checkpoints (and one at the first rollout end; 0 = off)
comparison:                      # printed at the end: policy vs analytic controller with/without compensation
  episodes: 3                    # held-out seeds comparison.seed + i (0 = skip)
  seed: 1000
# --- PPO hyperparameters (stable_baselines3.PPO)
policy: MlpPolicy
learning_rate: {type: linear, initial: 1.0e-4, final: 0.0}   # or a number; {type: constant, value: x}
n_steps: 256                     # per env; rollout = n_steps x n_envs = 4096 steps
batch_size: 512
n_epochs: 10
gamma: 0.99                      # 100-step (2 s) horizon at 50 Hz
gae_lambda: 0.95
clip_range: 0.2                  # a number or a schedule mapping
clip_range_vf: null
normalize_advantage: true
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
use_sde: false
sde_sample_freq: -1
target_kl: null
policy_kwargs:
  net_arch: {pi: [64, 64], vf: [64, 64]}
  activation_fn: tanh            # tanh | relu | elu | leaky_relu | gelu | silu
  log_std_init: -1.5             # exploration std 0.22 = 0.08 N per rotor, 0.05 N m per servo at residual_scale 0.03
  ortho_init: true
policy_init:                     # final action layer, set after SB3 built the policy
  action_net_gain: 0.001         # orthogonal weights x 0.001: untrained mean action ~1e-3 (~1 mN), i.e. the controller
  action_net_bias: zero          # zero | hover (full mode: the hover thrust) | 6 numbers in [-1, 1]
algorithm: ppo                   # ppo | sac (then a sac section; docs/training.md)
sac: null
behaviour_cloning: null          # agents/cloning.py: DAgger of the analytic controller before PPO (full mode only)
