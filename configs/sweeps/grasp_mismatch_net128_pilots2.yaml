# Issue "learned policies users can load and trust", residual under mismatch: four more one-seed knobs on
# the 128x128 config at 1M (seed 0; the reference, that config's seed 0, is -48.9 % with 100 % success;
# grasp_mismatch_net128_pilots.yaml tried the reward, the envs and the dead band):
#   vf256: a 256x256 value net with the 128x128 policy (the wider nets gained, 256x256 for both did not);
#   clip01: PPO's clip_range 0.1 (0.2): smaller policy steps per update;
#   std15: log_std_init -1.5 (-2): exploration std 0.22 (0.14);
#   relu: ReLU activations (tanh).
# Run: python -m agents.sweep configs/sweeps/grasp_mismatch_net128_pilots2.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/grasp_mismatch_net128_pilots2 --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/grasp_mismatch_net128_pilots2
seeds: [0]
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  vf256: {env_overrides.model_mismatch: {enabled: true}, policy_kwargs.net_arch: {pi: [128, 128], vf: [256, 256]}}
  clip01: {env_overrides.model_mismatch: {enabled: true}, clip_range: 0.1,
           policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
  std15: {env_overrides.model_mismatch: {enabled: true}, policy_kwargs.log_std_init: -1.5,
          policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
  relu: {env_overrides.model_mismatch: {enabled: true}, policy_kwargs.activation_fn: relu,
         policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
