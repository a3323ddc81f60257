# A tiny sweep to try the pipeline (python -m agents.sweep configs/sweeps/hover_smoke.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/hover_smoke): 2 configs x 2 seeds of
# configs/ppo_residual_hover.yaml (1 s hover episodes), 2048 steps each. Keys: agents/sweep.py.
base_config: configs/ppo_residual_hover.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/hover_smoke
seeds: [0, 1]                                  # training seeds; every config runs once per seed
total_timesteps: 2048                          # per trial (null: the base config's)
cpus_per_trial: 1                              # Ray resources of one trial
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base (or grid: key -> list of values)
  lr3e-4: {}
  lr1e-3: {learning_rate: 1.0e-3, policy_kwargs.log_std_init: -1.5}
