"""Packaging details that pyproject.toml cannot express: the configs as package data.

``configs/`` stays at the repository root (where users edit and read it), and a wheel
installs the same tree inside the package as ``odquad_gym/configs``, where
``odquad_gym.config.CONFIG_DIR`` finds it. ``find_packages`` cannot discover that
package (there is no ``odquad_gym/configs`` folder in the checkout), so it is added here
and mapped onto ``configs/`` with ``package_dir``.
"""

from setuptools import find_packages, setup

CONFIG_PACKAGE = "odquad_gym.configs"

setup(
    packages=[*find_packages(include=["odquad_gym", "odquad_gym.*", "agents", "agents.*"]), CONFIG_PACKAGE],
    package_dir={CONFIG_PACKAGE: "configs"},
    package_data={CONFIG_PACKAGE: ["*.yaml", "*.yml", "**/*.yaml", "**/*.yml"]},
)
