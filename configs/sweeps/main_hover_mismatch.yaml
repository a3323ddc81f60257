# The README's headline: the main job (configs/ppo_residual_hover_mismatch.yaml, the default of
# `python train.py`) over 5 training seeds, each 300k steps. Run:
# python -m agents.sweep configs/sweeps/main_hover_mismatch.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/main_hover_mismatch --episodes 20 --seed 1000 --skip 3
base_config: configs/ppo_residual_hover_mismatch.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/main_hover_mismatch
seeds: [0, 1, 2, 3, 4]                                  # training seeds; every config runs once per seed
total_timesteps: null                                   # per trial (null: the base config's 300k)
cpus_per_trial: 2                                       # one trial at a time: its 16 batched envs use both cores
max_concurrent: null                                    # null: as many trials at once as the CPUs allow
configs:                                                # name -> overrides of the base
  mismatch: {}
