"""Record an episode of an ODQuad env, the baseline's or a trained policy's, to an MP4 video or an animated GIF.

    python -m odquad_gym.envs.record --env ODQuad-GraspTransport-v0 --seconds 20            # runs/episode-<time>.mp4
    python -m odquad_gym.envs.record --policy zoo/ppo_residual_hover_mismatch/seed_0 --seconds 10  # a shipped policy
    python -m odquad_gym.envs.record --env ODQuad-Hover-v0 --out runs/hover.gif --seconds 5
    python -m odquad_gym.envs.record --at 8 14 26 --labels approach lift transport \
        --out docs/odquad_grasp_transport.png --width 400 --height 260      # the README's still images

Renders one frame per policy step (``render_mode="rgb_array"``, camera ``tracking``)
with an all-zero residual action, i.e. the paper's baseline controller alone, with a
progress bar over the simulated time. ``--policy FOLDER`` flies a trained policy instead,
on the env it was trained on (its id, action mode and overrides; ``--env`` is then not
used). The folder is read by the loader that the ``agents`` layer registers under the
entry point group :data:`POLICY_LOADER_GROUP` (``load_policy``, the safe formats only), so
this module, a layer below ``agents``, imports nothing above it; it needs the ``[train]``
extra (torch, SB3). The format follows the file's suffix:

* ``.mp4`` (the default): H.264 through imageio-ffmpeg, which ships its own ffmpeg
  binary (``pip install "odquad-gym[video]"``); every policy step is a frame (50 fps);
* ``.gif``: Pillow. GIF frame delays are multiples of 10 ms, so ``--every`` keeps one
  frame in N (the GIF default 2 gives 25 fps at the 50 Hz policy rate); GIFs are
  several times larger than the MP4 of the same episode.

* ``.png`` with ``--at T1 T2 ...``: one still per time (s), side by side, each titled
  with its ``--labels`` entry and time.

The episode stops early if it terminates. Headless Linux needs ``MUJOCO_GL=egl`` (set by
default when no display is present). The default output goes under the output root
(:mod:`odquad_gym.outputs`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import odquad_gym  # noqa: F401  (registers the envs, sets MUJOCO_GL before mujoco loads)
from odquad_gym import cli
from odquad_gym.outputs import timestamped

# the entry point group where the agents layer registers its run-folder loader (pyproject.toml): a loader is
# ``load_policy(folder) -> policy`` with ``policy(obs) -> action`` and the ``gym_id`` / ``gym_kwargs`` of its env
POLICY_LOADER_GROUP = "odquad_gym.policy_loaders"
POLICY_LOADER_NAME = "load_policy"

FORMATS = (".mp4", ".gif")
# frames kept per policy step by default: MP4 plays any rate; GIF delays are multiples of 10 ms (20 ms = 50 Hz
# is one, but browsers slow GIF delays under 20 ms down and the file is twice the size: one frame in 2)
DEFAULT_EVERY = {".mp4": 1, ".gif": 2}
MAX_SECONDS = 3600.0  # s, longest recording
# H.264 in yuv420p needs even frame sizes; imageio-ffmpeg would otherwise rescale to multiples of 16
MP4_MACRO_BLOCK = 2
MP4_QUALITY = 7  # imageio-ffmpeg's 0..10 scale: 7 keeps the drone's edges sharp at ~1/10 of the GIF's size


class _GifWriter:
    """An animated GIF written frame by frame (Pillow's GIF encoder, a palette per frame): nothing is kept."""

    def __init__(self, path: Path, fps: float):
        self.path, self.duration_ms = path, round(1000 / fps)
        self._file = None

    def append(self, frame) -> None:
        from PIL import GifImagePlugin, Image

        image = Image.fromarray(frame).convert("P", palette=Image.Palette.ADAPTIVE)  # what Image.save does
        if self._file is None:
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed by close()
            header, _ = GifImagePlugin.getheader(image.copy(), info={"loop": 0})
            self._file.write(b"".join(header))
        self._file.write(b"".join(GifImagePlugin.getdata(image, duration=self.duration_ms, include_color_table=True)))
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.write(b";")  # the GIF trailer
            self._file.close()
            self._file = None


class _Mp4Writer:
    def __init__(self, path: Path, fps: float, width: int, height: int):
        try:
            import imageio_ffmpeg
        except ImportError:
            raise RuntimeError(
                'MP4 output needs imageio-ffmpeg: pip install "odquad-gym[video]" (or write a .gif)'
            ) from None
        self._writer = imageio_ffmpeg.write_frames(
            str(path), (width, height), fps=fps, quality=MP4_QUALITY, macro_block_size=MP4_MACRO_BLOCK
        )
        self._writer.send(None)  # start ffmpeg

    def append(self, frame) -> None:
        self._writer.send(frame)

    def close(self) -> None:
        self._writer.close()


def load_policy(folder: str | Path):
    """The trained policy of run folder ``folder``, through the loader of :data:`POLICY_LOADER_GROUP`.

    A missing loader (the ``[train]`` extra or the package not installed) or a bad folder is a ValueError."""
    from importlib.metadata import entry_points

    found = entry_points(group=POLICY_LOADER_GROUP, name=POLICY_LOADER_NAME)
    if not found:
        raise ValueError(f"--policy: no policy loader is installed (entry point group {POLICY_LOADER_GROUP!r}); "
                         "install the package with its [train] extra: pip install -e \".[train]\"")
    try:
        loader = next(iter(found)).load()
    except ImportError as error:
        raise ValueError(f"--policy: the policy loader needs the [train] extra ({error})") from None
    return loader(folder)


def _make_env(env_id: str, env_kwargs: dict | None, width: int, height: int):
    import gymnasium as gym

    kwargs = {"action_mode": "residual", **(env_kwargs or {})}
    return gym.make(env_id, render_mode="rgb_array", render_width=width, render_height=height, **kwargs)


def _actor(env, policy):
    """``obs -> action``: ``policy``, or the all-zero residual (the controller alone) without one."""
    import numpy as np

    if policy is not None:
        return policy
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    return lambda observation: zero


def record(env_id: str, out: Path, seconds: float, seed: int = 0, every: int | None = None,
           width: int = 480, height: int = 360, progress_bar: bool = True, env_kwargs: dict | None = None,
           policy=None) -> int:
    """Write the video (format from ``out``'s suffix); returns the number of frames written.

    ``policy`` (``obs -> action``) flies the episode instead of the zero residual; ``env_kwargs`` are the
    ``gym.make`` keywords of ``env_id`` (default: the residual mode and the id's own config)."""
    from tqdm import tqdm

    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"--out: expected a file ending in one of {FORMATS}, got {str(out)!r}")
    if seconds <= 0:
        raise ValueError(f"--seconds: expected a positive duration, got {seconds}")
    every = DEFAULT_EVERY[suffix] if every is None else every
    if every < 1:
        raise ValueError(f"--every: expected an integer >= 1, got {every}")
    if suffix == ".mp4" and (width % MP4_MACRO_BLOCK or height % MP4_MACRO_BLOCK):
        raise ValueError(f"--width/--height: an MP4 needs even sizes, got {width} x {height}")
    env = _make_env(env_id, env_kwargs, width, height)
    try:
        observation, _ = env.reset(seed=seed)
        act = _actor(env, policy)
        dt = env.unwrapped.dt
        steps = round(seconds / dt)
        out.parent.mkdir(parents=True, exist_ok=True)
        fps = 1.0 / (dt * every)
        writer = _Mp4Writer(out, fps, width, height) if suffix == ".mp4" else _GifWriter(out, fps)
        count = 0

        def add(frame) -> None:
            nonlocal count
            writer.append(frame)
            count += 1

        add(env.render())
        with tqdm(total=steps, desc=f"recording {env_id}", unit="step", disable=not progress_bar,
                  file=sys.stderr) as bar:
            for step in range(steps):
                observation, _, terminated, truncated, info = env.step(act(observation))
                bar.update()
                if (step + 1) % every == 0:
                    add(env.render())
                if terminated or truncated:
                    bar.write(f"episode ended at t={info['time']:.2f} s ({info['termination_reason'] or 'time limit'})")
                    break
        writer.close()
    finally:
        env.close()
    return count


def snapshot(env_id: str, out: Path, times: list[float], labels: list[str] | None = None, seed: int = 0,
             width: int = 400, height: int = 260, env_kwargs: dict | None = None, policy=None) -> None:
    """Write one PNG of stills of the episode at ``times`` (s), side by side (``policy``, ``env_kwargs``: as
    :func:`record`)."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = sorted(float(t) for t in times)
    labels = labels or [""] * len(times)
    if len(labels) != len(times) or not times or times[0] < 0:
        raise ValueError(f"--at/--labels: expected as many labels as times >= 0, got {times} and {labels}")
    env = _make_env(env_id, env_kwargs, width, height)
    stills = []
    try:
        observation, _ = env.reset(seed=seed)
        act = _actor(env, policy)
        base = env.unwrapped
        for t in times:
            while base.loop.time < t - 0.5 * base.dt:
                observation, _, terminated, truncated, _ = env.step(act(observation))
                if terminated or truncated:
                    raise ValueError(f"--at: the episode ended at t={base.loop.time:.2f} s, before {t} s")
            stills.append(env.render())
    finally:
        env.close()
    figure, axes = plt.subplots(1, len(stills), figsize=(len(stills) * width / 100, (height + 20) / 100), dpi=100)
    for axis, image, label, t in zip(np.atleast_1d(axes), stills, labels, times):
        axis.imshow(image)
        axis.set_title(f"{label} ({t:g} s)" if label else f"{t:g} s", fontsize=9, pad=2)
        axis.axis("off")
    figure.subplots_adjust(left=0.005, right=0.995, bottom=0.0, top=0.92, wspace=0.02)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out)
    plt.close(figure)


def main(argv: list[str] | None = None) -> None:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ODQuad-GraspTransport-v0", help="registered env id")
    parser.add_argument("--out", type=cli.output_file, default=None,
                        help="file to write, .mp4 or .gif (default: runs/episode-<time>.mp4 under the output root)")
    parser.add_argument("--seconds", type=cli.float_in(0.0, MAX_SECONDS, low_open=True), default=5.0,
                        help="simulated seconds to record")
    parser.add_argument("--seed", type=cli.int_in(0), default=0, help="reset seed")
    parser.add_argument("--every", type=cli.int_in(1), default=None,
                        help="keep one frame every N policy steps (default 1 for MP4, 2 for GIF)")
    parser.add_argument("--width", type=cli.int_in(16, 1280), default=480, help="image width, px")
    parser.add_argument("--height", type=cli.int_in(16, 960), default=360, help="image height, px")
    parser.add_argument("--no-progress-bar", action="store_true")
    parser.add_argument("--at", type=float, nargs="+", default=None, metavar="T",
                        help="write stills at these times (s) to a PNG instead of a video")
    parser.add_argument("--labels", nargs="+", default=None, help="titles of the --at stills")
    parser.add_argument("--policy", type=cli.input_dir, default=None, metavar="FOLDER",
                        help="fly this trained policy (a run folder, e.g. zoo/<name>/seed_0) on its own env")
    args = parser.parse_args(argv)
    import gymnasium as gym

    env_id, env_kwargs, policy = args.env, None, None
    if args.policy is not None:
        try:
            policy = load_policy(args.policy)
        except ValueError as error:
            parser.error(str(error))
        env_id, env_kwargs = policy.gym_id, policy.gym_kwargs
    elif args.env not in gym.registry or not args.env.startswith("ODQuad-"):
        parser.error(f"--env: {args.env[:40]!r} is not an ODQuad id; one of {sorted(k for k in gym.registry if k.startswith('ODQuad-'))}")
    try:
        if args.at is not None:
            out = (args.out or timestamped("stills", ".png")).resolve()
            snapshot(env_id, out, args.at, args.labels, args.seed, args.width, args.height, env_kwargs, policy)
            print(f"wrote {out}")
            return
        out = (args.out or timestamped("episode", ".mp4")).resolve()
        count = record(env_id, out, args.seconds, args.seed, args.every, args.width, args.height,
                       progress_bar=not args.no_progress_bar, env_kwargs=env_kwargs, policy=policy)
    except ValueError as error:  # a bad suffix, size or time: one line
        parser.error(str(error))
    print(f"wrote {out} ({count} frames)")


if __name__ == "__main__":
    main(sys.argv[1:])
