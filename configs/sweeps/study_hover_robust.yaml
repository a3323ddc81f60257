# Issue "residuals you can trust on a plant you do not know", item 3: the GraspTransport robust recipe on
# the main job's task. configs/ppo_residual_hover_mismatch.yaml trained on a mixture of plants: 40 % nominal,
# the mismatch ranges widened (rotor lag to 50 ms, motion capture to 35 ms late, thrust gains 0.85-1.15), a
# 10-30 % rotor loss in 25 % of the episodes, with residual_deadband 0.1 and reward_action_size_weight 2.
# Chosen against the main job on validation episodes (docs/results.md), reported on the test range.
base_config: configs/ppo_residual_hover_mismatch.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_hover_robust
seeds: [0, 1, 2, 3, 4]
total_timesteps: null                                   # the base config's 300k per trial
cpus_per_trial: 0.4                                     # five trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  mix_db: {env_overrides.model_mismatch: {enabled: true, probability: 0.6, rotor_time_constant: [0.01, 0.05], mocap_latency: [0.0, 0.035], thrust_gain: [0.85, 1.15]}, env_overrides.fault_rotor_probability: 0.25, env_overrides.residual_deadband: 0.1, env_overrides.reward_action_size_weight: 2.0}
