# Issue "learned policies users can load and trust", full actions: behaviour cloning (DAgger, 3 rounds
# of one 10 s episode per env) of the analytic controller into a full-mode policy, no PPO after it
# (configs/ppo_full_hover_bc.yaml, total_timesteps 0), 5 training seeds.
# Run: python -m agents.sweep configs/sweeps/study_bc_full_hover.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_bc_full_hover --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_full_hover_bc.yaml      # paths are relative to the folder the command runs in
output: runs/sweeps/study_bc_full_hover
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
cpus_per_trial: 1                              # two trials at once on 2 cores, one Numba thread each
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  bc_full_hover: {}
