# Issue "learned policies users can load and trust", residual under mismatch, the issue's largest budget: the base
# residual GraspTransport config with the default model mismatch (the no-harm study's "mismatch" config,
# 300k there, 500k in study_grasp_mismatch_500k), 5 training seeds x 1M steps.
# Run: python -m agents.sweep configs/sweeps/study_grasp_mismatch_1m.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_mismatch_1m --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_mismatch_1m
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  mismatch: {env_overrides.model_mismatch: {enabled: true}}
