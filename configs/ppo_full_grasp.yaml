# PPO, full actions on ODQuad-GraspTransport-v0: the policy commands the 6 actuators itself
# (the analytic controller still runs and is observed, obs baseline_command, but is not applied).
# rl-zoo style: one flat mapping, every key explicit (agents/config.py validates it: an
# unknown key or a bad value is a ValueError naming the key). Steps are env (policy) steps
# at the full mode's 500 Hz, summed over the n_envs envs: 2M steps = 93 episodes of 43 s.
# The hyperparameters are ppo_full_hover.yaml's.
# --- environment
env_id: ODQuad-GraspTransport-v0
action_mode: full                # full: action -> [0, 12] N thrusts, [-7, 7] N m torques (affine)
env_overrides: {}                # configs/env/grasp_transport.yaml keys, e.g. {residual_scale: 0.1}
max_episode_steps: null          # null: the registry's (21500 for full actions); set it when env_overrides lengthen episodes
# --- run
seed: 0
total_timesteps: 2000000         # overall target of the run (also the target of --resume)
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
  freq: 250000                   # total env steps between evaluations (0 = off)
  episodes: 2                    # the same episodes every time (seeds from eval.seed)
  deterministic: true
  seed: 10000
checkpoint_freq: 250000          # total env steps between checkpoints (model + stats; 0 = off)
checkpoint_minutes: 5.0          # wall-clock minutes between checkpoints (and one at the first rollout end; 0 = off)
comparison:                      # printed at the end: policy vs analytic controller with/without compensation
  episodes: 3                    # held-out seeds comparison.seed + i (0 = skip)
  seed: 1000
# --- PPO hyperparameters (stable_baselines3.PPO)
policy: MlpPolicy
learning_rate: {type: linear, initial: 3.0e-4, final: 0.0}   # or a number; {type: constant, value: x}
n_steps: 512                     # per env; rollout = n_steps x n_envs = 8192 steps (1 s per env)
batch_size: 1024
n_epochs: 10
gamma: 0.998                     # 500-step (1 s) horizon at 500 Hz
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
  log_std_init: -1.5             # exploration std 0.22 = 1.3 N per rotor, 1.6 N m per servo (full range)
  ortho_init: true
policy_init:                     # final action layer, set after SB3 built the policy
  action_net_gain: 0.01          # SB3's own gain: the untrained mean action stays near the bias
  action_net_bias: hover         # start at the hover command (4 x 5.40 N, 0 N m); zero | hover | 6 numbers
algorithm: ppo                   # ppo | sac (then a sac section; docs/training.md)
sac: null
behaviour_cloning: null          # agents/cloning.py: DAgger of the analytic controller before PPO (full mode only)
