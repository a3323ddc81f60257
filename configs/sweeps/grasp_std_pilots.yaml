# Pilots for the no-harm residual (docs/results.md, "a residual that does no harm"), after
# grasp_batch_pilots.yaml: there a smaller exploration std (log_std_init -3, std 0.05) cut the
# nominal harm from +49.6 % to +3.7 % position at 300k steps with large batches, but the large
# batches learned little under mismatch (-4.5 %). Here the base config's batches (2048-step
# rollouts, 256-step minibatches) with log_std_init -3 and -4 (std 0.05 and 0.018, against 0.14).
# One training seed, 300k steps, on the nominal plant and with the default mismatch.
# Run: python -m agents.sweep configs/sweeps/grasp_std_pilots.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/grasp_std_pilots --episodes 10 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml
output: runs/sweeps/grasp_std_pilots
seeds: [0]
total_timesteps: 300000
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  nominal_std3: {policy_kwargs.log_std_init: -3.0}
  mismatch_std3: {policy_kwargs.log_std_init: -3.0, env_overrides.model_mismatch: {enabled: true}}
  nominal_std4: {policy_kwargs.log_std_init: -4.0}
  mismatch_std4: {policy_kwargs.log_std_init: -4.0, env_overrides.model_mismatch: {enabled: true}}
