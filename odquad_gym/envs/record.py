"""Record a baseline (zero-residual) episode of an ODQuad env to an animated GIF.

    python -m odquad_gym.envs.record --env ODQuad-GraspTransport-v0 --out episode.gif --seconds 5

Renders one frame per policy step (``render_mode="rgb_array"``, camera ``tracking``)
with an all-zero residual action, i.e. the paper's baseline controller alone, and
writes them with Pillow (GIF frame delays are multiples of 10 ms, so ``--every``
keeps one frame in N: the default 2 gives 25 fps at the 50 Hz policy rate). The episode
stops early if it terminates. Headless Linux needs ``MUJOCO_GL=egl`` (set by default
when no display is present).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import odquad_gym  # noqa: F401  (registers the envs, sets MUJOCO_GL before mujoco loads)


def record(env_id: str, out: Path, seconds: float, seed: int = 0, every: int = 2,
           width: int = 480, height: int = 360) -> int:
    """Write the GIF; returns the number of frames written."""
    import gymnasium as gym
    import numpy as np
    from PIL import Image

    if seconds <= 0:
        raise ValueError(f"--seconds: expected a positive duration, got {seconds}")
    if every < 1:
        raise ValueError(f"--every: expected an integer >= 1, got {every}")
    env = gym.make(env_id, action_mode="residual", render_mode="rgb_array", render_width=width, render_height=height)
    env.reset(seed=seed)
    steps = round(seconds / env.unwrapped.dt)
    frames = [env.render()]
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    for step in range(steps):
        _, _, terminated, truncated, info = env.step(zero)
        if (step + 1) % every == 0:
            frames.append(env.render())
        if terminated or truncated:
            print(f"episode ended at t={info['time']:.2f} s ({info['termination_reason'] or 'time limit'})")
            break
    env.close()
    images = [Image.fromarray(frame) for frame in frames]
    out.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(out, save_all=True, append_images=images[1:], duration=round(1000 * env.unwrapped.dt * every),
                   loop=0, optimize=False)
    return len(images)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ODQuad-GraspTransport-v0", help="registered env id")
    parser.add_argument("--out", type=Path, required=True, help="GIF file to write")
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds to record")
    parser.add_argument("--seed", type=int, default=0, help="reset seed")
    parser.add_argument("--every", type=int, default=2, help="keep one frame every N policy steps")
    parser.add_argument("--width", type=int, default=480, help="image width, px")
    parser.add_argument("--height", type=int, default=360, help="image height, px")
    args = parser.parse_args(argv)
    count = record(args.env, args.out, args.seconds, args.seed, args.every, args.width, args.height)
    print(f"wrote {args.out} ({count} frames)")


if __name__ == "__main__":
    main(sys.argv[1:])
