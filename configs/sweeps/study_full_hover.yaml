# The learning study, full-action PPO on ODQuad-Hover-v0 (ODQuad-Hover-Full-v0: 500 Hz, the
# rate at which the analytic controller itself passes 100 % through the full-action
# interface): 5 training seeds x 2M steps (the study's cap; 400 episodes of 10 s).
# Run: python -m agents.sweep configs/sweeps/study_full_hover.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_full_hover --episodes 20.
base_config: configs/ppo_full_hover.yaml       # paths are relative to the folder the command runs in
output: runs/sweeps/study_full_hover
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 2000000                       # per trial
cpus_per_trial: 2                              # one trial at a time: its 16 batched envs use both cores
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  full_hover: {}
