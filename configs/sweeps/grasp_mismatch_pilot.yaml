# Pilot of the learning study: residual PPO on ODQuad-GraspTransport-v0, on the nominal plant and
# with realistic model mismatch (docs/mismatch.md; also with a smaller residual range), 5 training
# seeds x 200k steps each (the default config's budget; the study itself asks for up to 1M).
# Run: python -m agents.sweep configs/sweeps/grasp_mismatch_pilot.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/grasp_mismatch_pilot --episodes 20 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/grasp_mismatch_pilot
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 200000                        # per trial
cpus_per_trial: 2                              # one trial at a time: its 16 batched envs use both cores
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  nominal: {}
  mismatch: {env_overrides.model_mismatch: {enabled: true}}
  mismatch_scale003: {env_overrides.model_mismatch: {enabled: true}, env_overrides.residual_scale: 0.03}
