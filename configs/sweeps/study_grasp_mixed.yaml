# Issue "learned policies users can load and trust": one residual for the plant the controller knows and for the
# ones it does not. study_grasp_mismatch_1m's config and budget (5 seeds x 1M steps), trained on a mix: each
# episode draws a mismatched plant with probability 0.5 and flies the nominal
# one otherwise (model_mismatch.probability), so that the policy meets the nominal plant, where it should
# correct nothing, as often as the others. Evaluated on the nominal plant and under the full mismatch (an
# --override of model_mismatch replaces the run's whole block, whose other keys take the env's defaults):
# python -m agents.sweep configs/sweeps/study_grasp_mixed.yaml, then
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_mixed --episodes 20 --seed 1000 --skip 3 --override 'model_mismatch={enabled: false}'
# python -m agents.evaluate --sweep runs/sweeps/study_grasp_mixed --episodes 20 --seed 1000 --skip 3 --override 'model_mismatch={enabled: true, probability: 1.0}'
base_config: configs/ppo_residual_grasp.yaml   # paths are relative to the folder the command runs in
output: runs/sweeps/study_grasp_mixed
seeds: [0, 1, 2, 3, 4]                         # training seeds; every config runs once per seed
total_timesteps: 1000000                       # per trial
cpus_per_trial: 0.5                            # four trials at once on 2 cores, one Numba thread each
max_concurrent: null                           # null: as many trials at once as the CPUs allow
configs:                                       # name -> overrides of the base
  mixed: {env_overrides.model_mismatch: {enabled: true, probability: 0.5}}
