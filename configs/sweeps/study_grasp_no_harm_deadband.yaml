# Issue "learned policies users can load and trust", a residual that does no harm: the residual's dead
# band (env key residual_deadband) over training seeds 0-4 on the nominal plant, 300k steps, 128x128 nets.
# The two best one-seed pilots of grasp_deadband_pilots.yaml:
#   db02_size10: the default residual_scale 0.1, a band of 0.2 and the action_size reward term 10
#     (seed 0: +1.0 % position, +0.2 % attitude);
#   small_db02: residual_scale 0.02, a band of 0.2, action_size 10 (seed 0: +0.2 %, +0.1 %).
# Seed 0 of each is the pilot's trial (the same resolved config): seeds 1-4 were trained here first, the
# pilots' seed_0 folders then copied into this output, and a second run of this file found all ten done.
# Run: python -m agents.sweep configs/sweeps/study_grasp_no_harm_deadband.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_no_harm_deadband --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_no_harm_deadband
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 300000                        # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  db02_size10: {env_overrides.residual_deadband: 0.2, env_overrides.reward_action_size_weight: 10.0,
                policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
  small_db02: {env_overrides.residual_deadband: 0.2, env_overrides.residual_scale: 0.02,
               env_overrides.reward_action_size_weight: 10.0, policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
