"""Record a baseline (zero-residual) episode of an ODQuad env to an MP4 video or an animated GIF.

    python -m odquad_gym.envs.record --env ODQuad-GraspTransport-v0 --seconds 20            # runs/episode-<time>.mp4
    python -m odquad_gym.envs.record --env ODQuad-Hover-v0 --out runs/hover.gif --seconds 5
    python -m odquad_gym.envs.record --at 8 14 26 --labels approach lift transport \
        --out docs/odquad_grasp_transport.png --width 400 --height 260      # the README's still images

Renders one frame per policy step (``render_mode="rgb_array"``, camera ``tracking``)
with an all-zero residual action, i.e. the paper's baseline controller alone, with a
progress bar over the simulated time. The format follows the file's suffix:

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


def record(env_id: str, out: Path, seconds: float, seed: int = 0, every: int | None = None,
           width: int = 480, height: int = 360, progress_bar: bool = True) -> int:
    """Write the video (format from ``out``'s suffix); returns the number of frames written."""
    import gymnasium as gym
    import numpy as np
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
    env = gym.make(env_id, action_mode="residual", render_mode="rgb_array", render_width=width, render_height=height)
    try:
        env.reset(seed=seed)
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
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        with tqdm(total=steps, desc=f"recording {env_id}", unit="step", disable=not progress_bar,
                  file=sys.stderr) as bar:
            for step in range(steps):
                _, _, terminated, truncated, info = env.step(zero)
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
             width: int = 400, height: int = 260) -> None:
    """Write one PNG of stills of the zero-residual episode at ``times`` (s), side by side."""
    import gymnasium as gym
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = sorted(float(t) for t in times)
    labels = labels or [""] * len(times)
    if len(labels) != len(times) or not times or times[0] < 0:
        raise ValueError(f"--at/--labels: expected as many labels as times >= 0, got {times} and {labels}")
    env = gym.make(env_id, action_mode="residual", render_mode="rgb_array", render_width=width, render_height=height)
    stills = []
    try:
        env.reset(seed=seed)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        base = env.unwrapped
        for t in times:
            while base.loop.time < t - 0.5 * base.dt:
                _, _, terminated, truncated, _ = env.step(zero)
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
    args = parser.parse_args(argv)
    import gymnasium as gym

    if args.env not in gym.registry or not args.env.startswith("ODQuad-"):
        parser.error(f"--env: {args.env[:40]!r} is not an ODQuad id; one of {sorted(k for k in gym.registry if k.startswith('ODQuad-'))}")
    try:
        if args.at is not None:
            out = (args.out or timestamped("stills", ".png")).resolve()
            snapshot(args.env, out, args.at, args.labels, args.seed, args.width, args.height)
            print(f"wrote {out}")
            return
        out = (args.out or timestamped("episode", ".mp4")).resolve()
        count = record(args.env, out, args.seconds, args.seed, args.every, args.width, args.height,
                       progress_bar=not args.no_progress_bar)
    except ValueError as error:  # a bad suffix, size or time: one line
        parser.error(str(error))
    print(f"wrote {out} ({count} frames)")


if __name__ == "__main__":
    main(sys.argv[1:])
