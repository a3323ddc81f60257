"""The README's quick API as a new user's first run: a fresh interpreter and no compiled kernels.

    python benchmarks/quick_api_cold.py [--rounds 3] [--checkout DIR ...]

Each round runs the first Python block of the README's "Quick API" section in a new process
whose ``NUMBA_CACHE_DIR`` is an empty temporary folder, so every kernel compiles, and prints
its wall time. With ``--checkout`` (other source trees, e.g. ``git worktree add`` of an older
commit) the rounds alternate between this tree and each of them, so the host's drift falls on
all. A benchmark, not a test.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from statistics import median

from odquad_gym.cli import ArgumentParser, int_in

ROOT = Path(__file__).resolve().parent.parent


def quick_api(readme: Path) -> str:
    """The first ```python block after the README's ``## Quick API`` heading."""
    text = readme.read_text(encoding="utf-8")
    section = text[text.index("## Quick API") :]
    return re.search(r"```python\n(.*?)```", section, re.DOTALL).group(1)


def cold_run(tree: Path, code: str) -> float:
    """Seconds of one run of ``code`` from ``tree``, every kernel compiled (an empty Numba cache)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(tree)}
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(prog="python benchmarks/quick_api_cold.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int_in(1, 20), default=3, help="runs per tree (default 3)")
    parser.add_argument("--checkout", type=Path, nargs="*", default=[], help="other source trees to alternate with")
    args = parser.parse_args(argv)
    code = quick_api(ROOT / "README.md")
    trees = [ROOT, *(path.resolve() for path in args.checkout)]
    times: dict[Path, list[float]] = {tree: [] for tree in trees}
    for round_ in range(args.rounds):
        for tree in trees:
            times[tree].append(cold_run(tree, code))
            print(f"round {round_ + 1} {tree}: {times[tree][-1]:.1f} s", flush=True)
    for tree in trees:
        print(f"median {median(times[tree]):.1f} s ({', '.join(f'{t:.1f}' for t in times[tree])}): {tree}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
