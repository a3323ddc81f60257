# Issue "learned policies users can load and trust", residual under mismatch: what the 128x128 config
# (study_grasp_mismatch_net128.yaml, -43.7 % over 5 seeds; its seed 0, the reference here, -48.9 %) may
# still gain at 1M, one training seed each (seed 0). Wider nets did not gain (grasp_mismatch_net_pilots.yaml:
# 256x256 -47.7 % on seed 0), nor a longer horizon. Here:
#   pos005: a sharper position reward (reward_position_scale 5 mm; 10 mm in the base config), the
#     position errors being 4-10 mm;
#   envs32: 32 envs of 64 steps per rollout (16 of 128): the same 2048 steps drawn from twice the plants;
#   penalty20: reward_termination_penalty 20 (0), against the lost episodes (success 98 % over 5 seeds);
#   deadband01: residual_deadband 0.1 (the gate of grasp_deadband_pilots.yaml) under mismatch.
# Run: python -m agents.sweep configs/sweeps/grasp_mismatch_net128_pilots.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/grasp_mismatch_net128_pilots --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/grasp_mismatch_net128_pilots
seeds: [0]
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  pos005: {env_overrides.model_mismatch: {enabled: true}, env_overrides.reward_position_scale: 0.005,
           policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
  envs32: {env_overrides.model_mismatch: {enabled: true}, n_envs: 32, n_steps: 64,
           policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
  penalty20: {env_overrides.model_mismatch: {enabled: true}, env_overrides.reward_termination_penalty: 20.0,
              policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
  deadband01: {env_overrides.model_mismatch: {enabled: true}, env_overrides.residual_deadband: 0.1,
               policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
