"""The paper's baseline: two-loop controller, momentum observer, filters (no simulator here)."""

from odquad_gym.control.config import ControllerConfig, LoopGains, ObserverConfig
from odquad_gym.control.controller import ActuatorCommand, TwoLoopController
from odquad_gym.control.observer import MomentumObserver

__all__ = [
    "ActuatorCommand",
    "ControllerConfig",
    "LoopGains",
    "MomentumObserver",
    "ObserverConfig",
    "TwoLoopController",
]
