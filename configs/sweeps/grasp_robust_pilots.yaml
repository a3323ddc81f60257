# Issue "residuals you can trust on a plant you do not know": one-seed pilots of a training mixture that
# holds the nominal plant, wider mismatch, rotor faults and heavy objects, on the clip_range 0.05 / 128x128
# config at 1M (seed 0). The shield (residual_shield) is a run-time layer: these are evaluated with it off
# and on, on the validation range (agents.protocol), under the conditions of configs/conditions.yaml.
#   mix:      40 % nominal plants, the mismatch ranges widened (rotor lag to 50 ms, motion capture to 35 ms
#             late, thrust gains 0.85-1.15), a 10-30 % rotor loss in 25 % and a 1.0-1.25 kg object in 20 %
#             of the episodes;
#   mix_db:   mix + residual_deadband 0.1 and reward_action_size_weight 2 (keeps out of the way);
#   mix_h25:  mix + observation_history 25 (the last 0.5 s of observations);
#   mix_size: mix + reward_action_size_weight 5 (a penalty on the residual's size, no band).
# Run: python -m agents.sweep configs/sweeps/grasp_robust_pilots.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/grasp_robust_pilots --split validation --episodes 50 --skip 3
#   --condition nominal --condition mismatch --condition rotor_lag_45ms.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/grasp_robust_pilots
seeds: [0]
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  mix: {env_overrides.model_mismatch: {enabled: true, probability: 0.6, rotor_time_constant: [0.01, 0.05], mocap_latency: [0.0, 0.035], thrust_gain: [0.85, 1.15]}, env_overrides.fault_rotor_probability: 0.25, env_overrides.fault_rotor_start_range: [0.0, 30.0], env_overrides.fault_object_probability: 0.2, clip_range: 0.05, policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}}
  mix_db: {env_overrides.model_mismatch: {enabled: true, probability: 0.6, rotor_time_constant: [0.01, 0.05], mocap_latency: [0.0, 0.035], thrust_gain: [0.85, 1.15]}, env_overrides.fault_rotor_probability: 0.25, env_overrides.fault_rotor_start_range: [0.0, 30.0], env_overrides.fault_object_probability: 0.2, clip_range: 0.05, policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}, env_overrides.residual_deadband: 0.1, env_overrides.reward_action_size_weight: 2.0}
  mix_h25: {env_overrides.model_mismatch: {enabled: true, probability: 0.6, rotor_time_constant: [0.01, 0.05], mocap_latency: [0.0, 0.035], thrust_gain: [0.85, 1.15]}, env_overrides.fault_rotor_probability: 0.25, env_overrides.fault_rotor_start_range: [0.0, 30.0], env_overrides.fault_object_probability: 0.2, clip_range: 0.05, policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}, env_overrides.observation_history: 25}
  mix_size: {env_overrides.model_mismatch: {enabled: true, probability: 0.6, rotor_time_constant: [0.01, 0.05], mocap_latency: [0.0, 0.035], thrust_gain: [0.85, 1.15]}, env_overrides.fault_rotor_probability: 0.25, env_overrides.fault_rotor_start_range: [0.0, 30.0], env_overrides.fault_object_probability: 0.2, clip_range: 0.05, policy_kwargs.net_arch: {pi: [128, 128], vf: [128, 128]}, env_overrides.reward_action_size_weight: 5.0}
