# Issue "learned policies users can load and trust", residual under mismatch: the best one-seed knob of
# grasp_mismatch_net128_pilots2.yaml, PPO's clip_range 0.1 (0.2) on the 128x128 config (seed 0: -49.3 %
# position, -21.5 % attitude, 100 % success; the 128x128 config's seed 0 -48.9 %), over training seeds 0-4
# at 1M. Seed 0 is the pilot's trial (the same resolved config): seeds 1-4 were trained here first (this
# file with seeds [1, 2, 3, 4] in the training snapshot), the pilot's seed_0 folder then copied into this
# output, and a second run of this file found all five done.
# Run: python -m agents.sweep configs/sweeps/study_grasp_mismatch_clip01.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_mismatch_clip01 --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_mismatch_clip01
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  clip01: {env_overrides.model_mismatch: {enabled: true}, clip_range: 0.1,
           policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
