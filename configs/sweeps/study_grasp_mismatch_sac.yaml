# Issue "learned policies users can load and trust", residual under mismatch, SAC against PPO on the same budget
# (the issue's third option): study_grasp_mismatch_500k's config, envs, policy net (64x64 tanh, log_std -2),
# reward, learning-rate schedule and budget (5 seeds x 500k steps), with SB3's SAC in place of PPO. SAC takes
# about 2.5x PPO's wall time per step here, so the budget is the 500k study's, not the 1M one's. One replay
# buffer of the whole run; 2 gradient steps of 256 samples per step of the 16 envs (one update per 8 env
# steps, 62.5k in all; PPO's 10 epochs over each 2048-step rollout make 19.5k); the entropy coefficient
# learned from 0.01 towards SB3's target -6 (6 actions); learning_starts 0: the first steps come from the
# near-zero residual, not from uniform actions (SB3's warm-up), which would shake the vehicle off its task.
# Run: python -m agents.sweep configs/sweeps/study_grasp_mismatch_sac.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_mismatch_sac --episodes 20 --seed 1000 --skip 3.
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_mismatch_sac
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 500000                        # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  mismatch_sac:
    env_overrides.model_mismatch: {enabled: true}
    algorithm: sac
    sac: {buffer_size: 500000, learning_starts: 0, tau: 0.005, train_freq: 1, gradient_steps: 2,
          ent_coef: auto_0.01, target_entropy: auto}
