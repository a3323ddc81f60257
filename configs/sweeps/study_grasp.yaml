# The learning study, residual PPO on ODQuad-GraspTransport-v0 with realistic model mismatch
# (docs/mismatch.md): 5 training seeds x 500k steps each (half the study's 1M cap: what the
# 2-core machine allowed in the session that ran it; the pilot, grasp_mismatch_pilot.yaml,
# is the same config at 200k). The nominal plant: study_grasp_nominal.yaml.
# Run: python -m agents.sweep configs/sweeps/study_grasp.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp --episodes 20 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 500000                        # per trial
cpus_per_trial: 2                              # one trial at a time: its 16 batched envs use both cores
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  mismatch: {env_overrides.model_mismatch: {enabled: true}}
