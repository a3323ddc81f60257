# The learning study, residual PPO on ODQuad-GraspTransport-v0 on the nominal plant (the
# controller knows the vehicle): 5 training seeds x 500k steps, as study_grasp.yaml's
# model-mismatch config.
# Run: python -m agents.sweep configs/sweeps/study_grasp_nominal.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_nominal --episodes 20 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_nominal
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 500000                        # per trial
cpus_per_trial: 2                              # one trial at a time: its 16 batched envs use both cores
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  nominal: {}
