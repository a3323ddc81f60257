# Issue "residuals you can trust on a plant you do not know": the 5-seed study of the pilots' finalist.
# configs/sweeps/grasp_robust_pilots.yaml's `mix_db` is the one pilot with no regression in any of the
# validation plants (nominal, default mismatch, rotor lag 45 ms; 50 episodes from 1000; docs/results.md):
# the training mixture (40 % nominal plants, wider mismatch, rotor faults, heavy objects) with
# residual_deadband 0.1 and reward_action_size_weight 2. Seed 0 is the pilot's trial; this file trains
# seeds 1-4 of the same resolved config. Run: python -m agents.sweep configs/sweeps/study_grasp_robust.yaml,
# then python -m agents.evaluate --runs <the 5 seeds> --split test --episodes 100 --skip 3 --condition all.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_robust
seeds: [1, 2, 3, 4]
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  mix_db: {env_overrides.model_mismatch: {enabled: true, probability: 0.6, rotor_time_constant: [0.01, 0.05], mocap_latency: [0.0, 0.035], thrust_gain: [0.85, 1.15]}, env_overrides.fault_rotor_probability: 0.25, env_overrides.fault_rotor_start_range: [0.0, 30.0], env_overrides.fault_object_probability: 0.2, clip_range: 0.05, policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}, env_overrides.residual_deadband: 0.1, env_overrides.reward_action_size_weight: 2.0}
