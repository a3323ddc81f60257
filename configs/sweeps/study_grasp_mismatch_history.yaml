# Issue "learned policies users can load and trust", residual under mismatch with an observation history (the
# issue's first option for per-episode dynamics): study_grasp_mismatch_1m's config and budget (5 seeds x 1M steps),
# each observation the last 4 policy steps' (80 ms at 50 Hz), newest first (env key observation_history).
# Run: python -m agents.sweep configs/sweeps/study_grasp_mismatch_history.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_mismatch_history --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_mismatch_history
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  mismatch_history: {env_overrides.model_mismatch: {enabled: true}, env_overrides.observation_history: 4}
