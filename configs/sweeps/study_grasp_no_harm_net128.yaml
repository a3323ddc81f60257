# Issue "learned policies users can load and trust", a residual that does no harm: the no-harm study's
# nominal_small (residual_scale 0.02 and the action_size reward term 10, on the nominal plant; +6.0 %
# position, +7.9 % attitude at 5 x 300k) with the 128x128 policy and value nets that gained under mismatch
# (study_grasp_mismatch_net128.yaml), the same budget, 5 training seeds.
# Run: python -m agents.sweep configs/sweeps/study_grasp_no_harm_net128.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_no_harm_net128 --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_no_harm_net128
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 300000                        # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  nominal_small_net128: {env_overrides.residual_scale: 0.02, env_overrides.reward_action_size_weight: 10.0,
                         policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
