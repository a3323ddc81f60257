# Issue "learned policies users can load and trust", residual GraspTransport: pilots of a low-passed
# residual (residual_filter_time_constant: the no-harm pilots trace the harm to the residual's
# step-to-step jitter), 1 training seed x 200k steps each, nominal plant and default model mismatch.
# Run: python -m agents.sweep configs/sweeps/grasp_filter_pilots.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/grasp_filter_pilots --episodes 10 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/grasp_filter_pilots
seeds: [0]                                     # training seeds; every config runs once per seed
total_timesteps: 200000                        # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  nominal_filter01: {env_overrides.residual_filter_time_constant: 0.1}
  mismatch_filter01: {env_overrides.residual_filter_time_constant: 0.1, env_overrides.model_mismatch: {enabled: true}}
  nominal_filter03: {env_overrides.residual_filter_time_constant: 0.3}
  mismatch_filter03: {env_overrides.residual_filter_time_constant: 0.3, env_overrides.model_mismatch: {enabled: true}}
