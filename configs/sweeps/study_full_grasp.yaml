# The learning study, full-action PPO on ODQuad-GraspTransport-v0 (ODQuad-GraspTransport-Full-v0,
# 500 Hz): 5 training seeds x 400k steps (19 episodes of 43 s each; reported whatever it
# reaches: the machine's time in the session that ran it did not allow the 2M cap).
# Run: python -m agents.sweep configs/sweeps/study_full_grasp.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_full_grasp --episodes 20.
base_config: configs/ppo_full_grasp.yaml       # paths are relative to the folder the command runs in
output: runs/sweeps/study_full_grasp
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 400000                        # per trial
cpus_per_trial: 2                              # one trial at a time: its 16 batched envs use both cores
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  full_grasp: {}
