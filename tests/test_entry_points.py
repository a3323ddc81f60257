"""The command lines: each entry point's usage line names it, and its choices are the config schema's."""

from __future__ import annotations

import importlib
import re
import sys
import tomllib

import pytest

from agents.config import VEC_ENVS
from tests.test_layers import ROOT

SCRIPTS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
INSTALLED_AGENTS = "odquad_gym.agents"  # setup.py installs the repository's agents/ under this name


def repo_module(target: str) -> str:
    """The module of an entry point (``odquad_gym.agents.training:main``) as the checkout imports it."""
    module = target.split(":")[0]
    return "agents" + module.removeprefix(INSTALLED_AGENTS) if module.startswith(INSTALLED_AGENTS + ".") else module


def help_text(script: str, monkeypatch, capsys) -> str:
    """``SCRIPT --help`` as the installed script prints it (sys.argv[0] is the script's path)."""
    function = SCRIPTS[script].split(":")[1]
    main = getattr(importlib.import_module(repo_module(SCRIPTS[script])), function)
    monkeypatch.setattr(sys, "argv", [f"/venv/bin/{script}", "--help"])
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_every_entry_point_names_itself_in_its_usage(script, monkeypatch, capsys):
    assert help_text(script, monkeypatch, capsys).startswith(f"usage: {script} ")


def vec_env_choices(text: str) -> list[str] | None:
    found = re.search(r"--vec-env \{([a-z,]+)\}", text)
    return found.group(1).split(",") if found else None


def test_train_offers_the_config_schemas_vec_envs(monkeypatch, capsys):
    assert vec_env_choices(help_text("odquad-train", monkeypatch, capsys)) == list(VEC_ENVS)


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_every_vec_env_flag_offers_the_schemas_names(script, monkeypatch, capsys):
    """evaluate's --vec-env offers the schema's kinds that run in one process (batched, dummy), by the same names."""
    choices = vec_env_choices(help_text(script, monkeypatch, capsys))
    assert choices is None or set(choices) <= set(VEC_ENVS), (script, choices)


def test_train_accepts_the_configs_default_vec_env():
    from agents.training import build_parser

    assert build_parser().parse_args(["--vec-env", "batched"]).vec_env == "batched"
