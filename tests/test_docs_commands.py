"""Every command shown in the README and in docs/ runs as written.

Each ``python -m <module> ...`` / ``python <script>.py ...`` line of a shell block is
parsed by the command's own argument parser (its modules import, its flags exist, its
values pass the same checks as on the command line, its input files exist), stopping
before the command does its work; the short read-only ones run whole.
"""

from __future__ import annotations

import argparse
import glob
import re
import runpy
import shlex
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration  # imports every CLI (SB3, Ray): outside the 60-s edit loop

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", ROOT / "zoo" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# templates, not commands: a placeholder the reader fills in (an example run folder's time
# stamp, a cluster address, a peer's venv)
TEMPLATE = re.compile(r"<[a-z-]+>|\[DIR \.\.\.\]|20250101-120000|--address 10\.0\.0\.1|\bR/bin/python\b")
SHELL_BLOCK = re.compile(r"```(?:bash|sh|shell|console)\n(.*?)```", re.DOTALL)
EXTERNAL = {"pytest", "rl_zoo3.train", "build", "pip"}  # other projects' CLIs: only their import is checked
# a command's leading environment assignments (NUMBA_NUM_THREADS=1 python ...): the command is checked without them
ENV_ASSIGNMENTS = re.compile(r"^(?:[A-Z_][A-Z0-9_]*=\S*\s+)+")


def _commands() -> list[tuple[str, str]]:
    """(page, command) for every python command of the pages' shell blocks, continuations joined."""
    found = []
    for page in PAGES:
        for block in SHELL_BLOCK.findall(page.read_text()):
            text = block.replace("\\\n", " ")
            for line in text.splitlines():
                line = line.split(" #")[0].strip()
                for part in (ENV_ASSIGNMENTS.sub("", p.strip()) for p in line.split("&&")):
                    if part.startswith("python ") and not TEMPLATE.search(part):
                        found.append((page.name, part))
    return found


COMMANDS = _commands()


class _Parsed(Exception):
    """Raised once the command line parsed: the command is valid, its work is not wanted here."""


def _expand(words: list[str]) -> list[str]:
    """The shell's glob expansion of the arguments (relative to the repo root)."""
    out = []
    for word in words:
        matches = sorted(glob.glob(word, root_dir=ROOT)) if any(c in word for c in "*?[") else []
        out.extend(matches or [word])
    return out


def _target(words: list[str]) -> tuple[str, list[str], bool]:
    """(module or script path, argv, is_module) of a ``python ...`` command."""
    words = words[1:]
    if words[0] == "-m":
        return words[1], words[2:], True
    return str(ROOT / words[0]), words[1:], False


def test_the_pages_show_commands():
    assert len(COMMANDS) >= 20, COMMANDS
    assert any(command == "python train.py" for _, command in COMMANDS)


def _parse_failure(command: str, monkeypatch) -> str | None:
    """None when ``command``'s own parser accepts it; else why not."""
    words = _expand(shlex.split(command))
    target, argv, is_module = _target(words)
    if target.split(".")[0] in EXTERNAL:
        __import__(target)
        return None
    original = argparse.ArgumentParser.parse_args

    def parse_and_stop(self, args=None, namespace=None):
        original(self, args, namespace)
        raise _Parsed

    with monkeypatch.context() as patch:
        patch.setattr(argparse.ArgumentParser, "parse_args", parse_and_stop)
        patch.chdir(ROOT)
        patch.setattr(sys, "argv", [target, *argv])
        try:
            runpy.run_module(target, run_name="__main__") if is_module else runpy.run_path(target, run_name="__main__")
        except _Parsed:
            # a config or sweep file that the command reads is checked after parsing: it must exist too
            missing = [w for w in argv if w.endswith((".yaml", ".yml")) and not (ROOT / w).is_file()]
            return f"reads {missing}, which do not exist" if missing else None
        except SystemExit as exit_:
            return f"exits {exit_.code} while parsing its arguments"
    return "ran without parsing a command line"


@pytest.mark.filterwarnings("ignore:.*found in sys.modules:RuntimeWarning")
@pytest.mark.parametrize(("page", "command"), COMMANDS, ids=[f"{p}: {c[:60]}" for p, c in COMMANDS])
def test_every_command_of_the_pages_parses(page, command, monkeypatch):
    failure = _parse_failure(command, monkeypatch)
    assert failure is None, f"{page}: `{command}` {failure}"


@pytest.mark.filterwarnings("ignore:.*found in sys.modules:RuntimeWarning")
@pytest.mark.parametrize(
    "command",
    ["python -m agents.evaluate --no-such-flag", "python -m agents.sweep configs/sweeps/no_such_sweep.yaml",
     "python train.py --n-envs 0"],
)
def test_a_wrong_command_is_caught(command, monkeypatch):
    assert _parse_failure(command, monkeypatch) in (
        "exits 2 while parsing its arguments", "reads ['configs/sweeps/no_such_sweep.yaml'], which do not exist"
    )


def test_the_results_table_command_runs_as_written(capsys, monkeypatch):
    """The short read-only command of the results page runs whole and prints its table."""
    (command,) = [c for _, c in COMMANDS if c.startswith("python -m agents.sweep_eval")][:1]
    _, argv, _ = _target(_expand(shlex.split(command)))
    monkeypatch.chdir(ROOT)
    from agents.sweep_eval import main

    assert main(argv) == 0
    assert "| sweep / config |" in capsys.readouterr().out
