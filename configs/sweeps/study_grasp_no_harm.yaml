# Issue "learned policies users can load and trust", a residual that does no harm: residual PPO on
# ODQuad-GraspTransport-v0 on the current baseline, 5 training seeds per config:
#   nominal_small / mismatch_small: the no-harm candidate of the pilots (docs/results.md): a residual
#     5x smaller (residual_scale 0.02, action 1 = 0.24 N per rotor, 0.14 N m per servo) and the
#     action_size reward term (-10 * mean(a^2)), on the nominal plant and with the default mismatch;
#   mismatch: the base config (residual_scale 0.1, no action_size term) with the default mismatch.
# Run: python -m agents.sweep configs/sweeps/study_grasp_no_harm.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_no_harm --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_no_harm
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 300000                        # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  nominal_small: {env_overrides.residual_scale: 0.02, env_overrides.reward_action_size_weight: 10.0}
  mismatch_small: {env_overrides.residual_scale: 0.02, env_overrides.reward_action_size_weight: 10.0,
                   env_overrides.model_mismatch: {enabled: true}}
  mismatch: {env_overrides.model_mismatch: {enabled: true}}
