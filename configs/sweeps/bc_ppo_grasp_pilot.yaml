# Issue "learned policies users can load and trust", full actions: behaviour cloning then PPO fine-tuning
# on ODQuad-GraspTransport-v0 (configs/ppo_full_grasp_bc.yaml), 1 training seed x 1M PPO steps after the
# cloning, with a smaller exploration noise (std 0.05 = 0.3 N per rotor) and learning rate than PPO from
# scratch, so that the first updates (against a value net that has not learnt yet) keep the cloned policy.
# Run: python -m agents.sweep configs/sweeps/bc_ppo_grasp_pilot.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/bc_ppo_grasp_pilot --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_full_grasp_bc.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/bc_ppo_grasp_pilot
seeds: [0]                                     # training seeds; every config runs once per seed
total_timesteps: 1000000                       # PPO steps per trial, after the cloning
cpus_per_trial: 2                              # one trial: its 16 batched envs use both cores
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  bc_ppo: {policy_kwargs.log_std_init: -3.0, learning_rate: 1.0e-4}
