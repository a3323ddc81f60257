# The learning study, residual PPO on ODQuad-Track-v0 (after the baseline fix), nominal plant
# and realistic model mismatch (docs/mismatch.md): 5 training seeds x 200k steps (the pilot's
# budget; the machine's time in the session that ran it did not allow more).
# Run: python -m agents.sweep configs/sweeps/study_track.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_track --episodes 20 --skip 3.
base_config: configs/ppo_residual_track.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_track
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 200000                        # per trial
cpus_per_trial: 2                              # one trial at a time: its 16 batched envs use both cores
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  nominal: {}
  mismatch: {env_overrides.model_mismatch: {enabled: true}}
