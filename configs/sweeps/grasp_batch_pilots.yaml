# Pilots for the no-harm residual (docs/results.md, "a residual that does no harm"): is the nominal
# harm PPO's update noise? The pilots' finding was that the nominal-trained residual flies a
# worse controller although its own return is lower than the controller's (3233-3314 against
# 3457 on the no-harm study's nominal episodes), i.e. PPO does not find the zero residual. Larger
# rollouts and minibatches (8192 and 2048 steps against 2048 and 256) average 8x more samples per
# gradient step; a smaller exploration std (log_std_init -3, std 0.05 against 0.14) keeps the
# returns' noise from the exploration down and the clipped mean moves smaller.
# One training seed, 300k steps, on the nominal plant and with the default mismatch.
# Run: python -m agents.sweep configs/sweeps/grasp_batch_pilots.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/grasp_batch_pilots --episodes 10 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml
output: runs/sweeps/grasp_batch_pilots
seeds: [0]
total_timesteps: 300000
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null
configs:
  nominal_big: {n_steps: 512, batch_size: 2048}
  mismatch_big: {n_steps: 512, batch_size: 2048, env_overrides.model_mismatch: {enabled: true}}
  nominal_big_std3: {n_steps: 512, batch_size: 2048, policy_kwargs.log_std_init: -3.0}
  mismatch_big_std3: {n_steps: 512, batch_size: 2048, policy_kwargs.log_std_init: -3.0,
                      env_overrides.model_mismatch: {enabled: true}}
