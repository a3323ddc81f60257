"""Build the parts an env composes: model, plant, controller, observer, sensor, closed loop.

The controller-side Euler-Lagrange model is the compiled
:class:`odquad_gym.fast.FastODQuadModel` when it imports (the NumPy
:class:`~odquad_gym.model.ODQuadModel` makes every 1 kHz step cost about a
millisecond); methods the fast model does not (yet) provide, e.g. ``rotations`` and
``rotational_axes``, come from the NumPy model. ``model_backend(model)`` says which.
"""

from __future__ import annotations

import numpy as np

from odquad_gym.closed_loop import ClosedLoop
from odquad_gym.control import ControllerConfig, MomentumObserver, TwoLoopController
from odquad_gym.fast.closed_loop import FastClosedLoop
from odquad_gym.model import ODQuadModel
from odquad_gym.params import ODQuadParams
from odquad_gym.plant import ODQuadPlant, SceneGeometry
from odquad_gym.sensors import SensorModel
from odquad_gym.trajectories import Hover

try:  # the compiled model is optional
    from odquad_gym.fast import FastODQuadModel
except ImportError:  # pragma: no cover - depends on the installation
    FastODQuadModel = None

# what TwoLoopController, MomentumObserver and ClosedLoop call on the model
MODEL_METHODS = (
    "mass_matrix", "gravity_vector", "coriolis_matrix", "contact_jacobian",
    "generalized_force", "rotations", "rotational_axes",
)


class MixedModel:
    """The fast model's methods where it has them, the NumPy model's otherwise."""

    def __init__(self, fast, reference: ODQuadModel) -> None:
        self.fast = fast
        self.reference = reference
        self.params = reference.params

    def __getattr__(self, name: str):
        # only called for names not found normally; guard the two parts (pickle, copy)
        if name.startswith("_") or name in ("fast", "reference", "params"):
            raise AttributeError(name)
        return getattr(self.fast if hasattr(self.fast, name) else self.reference, name)


def make_model(params: ODQuadParams):
    """FastODQuadModel if importable and complete, a MixedModel if partial, else ODQuadModel."""
    if FastODQuadModel is None:
        return ODQuadModel(params)
    fast = FastODQuadModel(params)
    if all(hasattr(fast, name) for name in MODEL_METHODS):
        return fast
    return MixedModel(fast, ODQuadModel(params))


def model_backend(model) -> str:
    if isinstance(model, MixedModel):
        missing = [name for name in MODEL_METHODS if not hasattr(model.fast, name)]
        return f"fast (numpy for {', '.join(missing)})"
    return "fast" if FastODQuadModel is not None and isinstance(model, FastODQuadModel) else "numpy"


def build_closed_loop(
    params: ODQuadParams,
    scene: SceneGeometry,
    config: dict,
    model=None,
    controller_config: ControllerConfig | None = None,
    loop_class: type = FastClosedLoop,
) -> ClosedLoop | FastClosedLoop:
    """The compiled loop (or ``loop_class=ClosedLoop``, the reference it is tested equal to)
    with a placeholder trajectory and sensor generator (the env sets both at reset)."""
    plant = ODQuadPlant(params, scene, motor_lag=config["motor_lag"])
    if not np.isclose(plant.timestep, 1e-3):
        raise ValueError(f"plant timestep: the envs run physics and control at 1 kHz, got {plant.timestep} s")
    model = make_model(params) if model is None else model
    controller_config = config["controller"] if controller_config is None else controller_config
    controller_config = controller_config.replace(wrench_compensation=config["wrench_compensation"])
    dt = plant.timestep
    controller = TwoLoopController(model, controller_config, dt)
    observer = MomentumObserver(model, controller_config.observer, dt)
    sensor = SensorModel(config["sensor_noise"], dt, np.random.default_rng(0))
    return loop_class(plant, controller, observer, sensor, Hover(scene.vehicle_start))
