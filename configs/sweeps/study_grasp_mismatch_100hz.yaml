# Issue "learned policies users can load and trust", residual under mismatch at a policy rate of 100 Hz:
# the base residual GraspTransport config with the default model mismatch, the policy acting every
# 10 ms instead of 20 ms. The same simulated time as study_grasp_mismatch_500k (1M steps of 10 ms =
# 500k of 20 ms), the same discount horizon (gamma 0.995 at 100 Hz = 0.99 at 50 Hz: 2 s) and the same
# simulated time per rollout (n_steps 256 x 16 envs x 10 ms); episodes of 4300 steps (43 s).
# Run: python -m agents.sweep configs/sweeps/study_grasp_mismatch_100hz.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_mismatch_100hz --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_mismatch_100hz
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  mismatch_100hz: {env_overrides.model_mismatch: {enabled: true}, env_overrides.policy_rate_hz: 100,
                   max_episode_steps: 4300, gamma: 0.995, n_steps: 256}
