"""Packaging details that pyproject.toml cannot express: two folders installed under other names.

* ``configs/`` stays at the repository root (where users edit and read it), and a wheel
  installs the same tree inside the package as ``odquad_gym/configs``, where
  ``odquad_gym.config.CONFIG_DIR`` finds it.
* ``agents/`` stays at the repository root too (``python -m agents.evaluate``, ``train.py``
  and the tests import it as ``agents`` from a checkout), and a wheel installs it as
  ``odquad_gym.agents``: no top-level name but ``odquad_gym`` (``agents`` is taken by other
  distributions, e.g. openai-agents). Its modules import each other relatively, so the
  one tree works under both names; the console scripts (pyproject.toml) name the installed one.

``find_packages`` cannot discover either package (neither folder is inside ``odquad_gym/``
in the checkout), so both are added here and mapped with ``package_dir``.
"""

from setuptools import find_packages, setup

CONFIG_PACKAGE = "odquad_gym.configs"
AGENTS_PACKAGE = "odquad_gym.agents"

setup(
    packages=[*find_packages(include=["odquad_gym", "odquad_gym.*"]), CONFIG_PACKAGE, AGENTS_PACKAGE],
    package_dir={CONFIG_PACKAGE: "configs", AGENTS_PACKAGE: "agents"},
    package_data={CONFIG_PACKAGE: ["*.yaml", "*.yml", "**/*.yaml", "**/*.yml"]},
)
