"""Train a PPO policy on an ODQuad env (thin CLI over ``agents.training``).

    python train.py                                       # configs/ppo_residual_hover_mismatch.yaml
    python train.py --config configs/ppo_residual_hover.yaml --total-timesteps 20000 --seed 1
    python train.py --resume runs/ppo_residual_hover_mismatch-20250101-120000 --total-timesteps 400000

Writes a run folder (default ``runs/<config>-<timestamp>``; see ``agents/run_folder.py``),
saves it on Ctrl-C / SIGTERM (exit status 130 / 143) and, when training finishes,
prints the comparison with the analytic controller (``agents.evaluate``).
"""

import sys

from agents.training import main

if __name__ == "__main__":
    sys.exit(main())
