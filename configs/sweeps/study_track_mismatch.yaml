# Issue "learned policies users can load and trust", residual Track on the current baseline: the residual
# Track config with the default model mismatch (where a residual has something to correct), 5 training
# seeds x 200k steps (the former baseline's study_track budget).
# Run: python -m agents.sweep configs/sweeps/study_track_mismatch.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_track_mismatch --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_track.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_track_mismatch
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 200000                        # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  mismatch: {env_overrides.model_mismatch: {enabled: true}}
