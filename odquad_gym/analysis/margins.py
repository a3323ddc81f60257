"""Stability margins of the 1 kHz loop against what real actuators and sensors do.

    python -m odquad_gym.analysis.margins [--out docs/analysis] [--poses "hover yaw 0,roll/pitch 15"]

Built on :mod:`odquad_gym.analysis.linearize`: at each trim point the loop is linearized
with the plant changed (:class:`~odquad_gym.analysis.linearize.PlantChange`) while the
controller keeps the nominal vehicle, and it is stable while the spectral radius of its
one-period map is below 1. Each margin is the boundary of that region along one axis,
found by bisection (the other axes nominal):

* ``rotor_time_constant_s``: the largest uniform rotor lag (s) that stays stable;
* ``delay_margin_s``: the largest motion-capture latency (position, attitude, linear
  velocity; whole 1 kHz samples) that stays stable;
* ``mass_scale``, ``thrust_gain``: the stable range of a uniform factor on every body's
  mass and on every rotor's thrust (a lighter vehicle or stronger rotors raise the loop
  gain by the same ratio).

for each controller of :data:`CONTROLLERS` (the default, the default before the margin
changes, and the paper's exact settings, ``configs/controller/paper_exact.yaml``), with
and without wrench compensation, at the trim poses of ``linearize.default_trims``. A
stability-region figure maps rho over (rotor lag x mass scale) at hover for the default
and the former default. Writes ``margins.json`` and ``stability_region.png``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from odquad_gym import cli
from odquad_gym.analysis.linearize import LinearizedLoop, PlantChange, TrimPoint, default_trims, modes
from odquad_gym.config import CONFIG_DIR
from odquad_gym.control import ControllerConfig
from odquad_gym.outputs import save_figure, write_json
from odquad_gym.sensors import MAX_POSE_LATENCY

SAMPLE_PERIOD = 1e-3  # s, the loop's control period: latencies are whole samples of it
BISECTIONS = 7  # halvings of each search interval
# searched ranges: (low, high) of each axis; a margin at an end means "at least"
LAG_RANGE = (0.002, 0.15)  # s
MASS_RANGE = (0.3, 3.0)
THRUST_GAIN_RANGE = (0.3, 3.0)
REGION_LAGS_MS = np.arange(10.0, 91.0, 8.0)
REGION_MASSES = np.round(np.arange(0.7, 1.31, 0.075), 3)
PAPER_EXACT_FILE = CONFIG_DIR / "controller" / "paper_exact.yaml"
# the default before the margin analysis: Table 1's joint gains, no rotor-lag lead, eta not
# delayed in the observer
FORMER_DEFAULT = {
    "gains": {"joints": {"kp": [375.0, 375.0], "kd": [25.5, 25.5], "ki": [150.0, 150.0]}},
    "rotor_lag_compensation": {"enabled": False},
    "observer": {"translational_delay": 0.0},
}


def controllers() -> dict[str, ControllerConfig]:
    return {
        "default": ControllerConfig.default(),
        "former default": ControllerConfig.default_with(FORMER_DEFAULT),
        "paper exact": ControllerConfig.from_yaml(PAPER_EXACT_FILE),
    }


def spectral_radius(trim: TrimPoint, config: ControllerConfig, change: PlantChange, settle_s: float) -> float:
    system = LinearizedLoop(trim, controller_config=config, plant_change=change)
    system.settle(settle_s)
    jacobian, _ = system.jacobian()
    return modes(jacobian, system.loop.control_period, system.labels(), system.nv)[0]["modulus"]


def boundary(stable: Callable[[float], bool], inside: float, outside: float) -> float:
    """The stable end of the boundary between ``inside`` (stable) and ``outside``; ``outside``
    itself when it is stable too, ``inside`` when nothing past it is."""
    if stable(outside):
        return outside
    for _ in range(BISECTIONS):
        middle = 0.5 * (inside + outside)
        if stable(middle):
            inside = middle
        else:
            outside = middle
    return inside


def margins(trim: TrimPoint, config: ControllerConfig, settle_s: float) -> dict:
    def stable(**change) -> bool:
        return spectral_radius(trim, config, PlantChange(**change), settle_s) < 1.0

    nominal = stable()
    result: dict = {"pose": trim.name, "compensation": trim.compensation, "stable_nominal": nominal}
    if not nominal:
        return result
    result["rotor_time_constant_s"] = boundary(lambda tau: stable(rotor_time_constant=tau), *LAG_RANGE)
    result["mass_scale"] = [boundary(lambda m: stable(mass_scale=m), 1.0, MASS_RANGE[0]),
                            boundary(lambda m: stable(mass_scale=m), 1.0, MASS_RANGE[1])]
    result["thrust_gain"] = [boundary(lambda g: stable(thrust_gain=g), 1.0, THRUST_GAIN_RANGE[0]),
                             boundary(lambda g: stable(thrust_gain=g), 1.0, THRUST_GAIN_RANGE[1])]
    # delay: whole samples, bisected over integers
    low, high = 0, round(MAX_POSE_LATENCY / SAMPLE_PERIOD)
    if stable(latency=high * SAMPLE_PERIOD):
        low = high
    while high - low > 1:
        middle = (low + high) // 2
        if stable(latency=middle * SAMPLE_PERIOD):
            low = middle
        else:
            high = middle
    result["delay_margin_s"] = low * SAMPLE_PERIOD
    return result


def region(config: ControllerConfig, settle_s: float) -> np.ndarray:
    """rho over REGION_LAGS_MS x REGION_MASSES at the hover trim."""
    trim = TrimPoint("hover yaw 0")
    return np.array([[spectral_radius(trim, config, PlantChange(rotor_time_constant=lag / 1e3, mass_scale=mass),
                                      settle_s) for mass in REGION_MASSES] for lag in REGION_LAGS_MS])


def plot_regions(regions: dict[str, np.ndarray], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(regions), figsize=(5.2 * len(regions), 4.2), sharey=True)
    for axis, (name, rho) in zip(np.atleast_1d(axes), regions.items()):
        image = axis.pcolormesh(REGION_MASSES, REGION_LAGS_MS, np.log10(np.maximum(rho, 1e-12)),
                                cmap="coolwarm", vmin=-3e-3, vmax=3e-3, shading="nearest")
        axis.contour(REGION_MASSES, REGION_LAGS_MS, rho, levels=[1.0], colors="k")
        axis.axhline(20.0, color="0.3", ls=":", lw=1)
        axis.set_title(f"{name}: stable below the black line")
        axis.set_xlabel("vehicle mass scale (controller: 1)")
    np.atleast_1d(axes)[0].set_ylabel("uniform rotor time constant (ms; controller assumes 20)")
    figure.colorbar(image, ax=axes, label="log10 spectral radius (< 0: stable)")
    save_figure(figure, path)


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="folder for margins.json and stability_region.png")
    parser.add_argument("--poses", default=None, help="comma-separated trim poses (default: all of linearize's)")
    parser.add_argument("--settle", type=float, default=4.0, help="s flown to each trim before linearizing")
    parser.add_argument("--no-region", action="store_true", help="skip the (rotor lag x mass) figure")
    args = parser.parse_args(argv)
    if not 0.1 <= args.settle <= 60.0:
        parser.error(f"--settle: {args.settle} s is outside [0.1, 60]")
    trims = [trim for trim in default_trims() if trim.motor_lag]
    known = list(dict.fromkeys(trim.name for trim in trims))
    if args.poses is not None:
        wanted = [name.strip() for name in args.poses.split(",")]
        unknown = [name for name in wanted if name not in known]
        if unknown:
            parser.error(f"--poses: unknown pose {unknown[0]!r}; known: {known}")
        trims = [trim for trim in trims if trim.name in wanted]
    results: dict = {"controllers": {}}
    for name, config in controllers().items():
        rows = [margins(trim, config, args.settle) for trim in trims]
        results["controllers"][name] = rows
        for row in rows:
            if not row["stable_nominal"]:
                print(f"{name:<15} {row['pose']:<20} comp {row['compensation']!s:<5} unstable on the nominal plant")
                continue
            print(f"{name:<15} {row['pose']:<20} comp {row['compensation']!s:<5} "
                  f"rotor lag <= {1e3 * row['rotor_time_constant_s']:.1f} ms, delay <= {1e3 * row['delay_margin_s']:.0f} ms, "
                  f"mass x [{row['mass_scale'][0]:.2f}, {row['mass_scale'][1]:.2f}], "
                  f"thrust gain x [{row['thrust_gain'][0]:.2f}, {row['thrust_gain'][1]:.2f}]", flush=True)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        if not args.no_region:
            configs = controllers()
            regions = {name: region(configs[name], args.settle) for name in ("default", "former default")}
            results["region"] = {"rotor_time_constant_ms": REGION_LAGS_MS.tolist(), "mass_scale": REGION_MASSES.tolist(),
                                 "spectral_radius": {name: rho.tolist() for name, rho in regions.items()}}
            plot_regions(regions, args.out / "stability_region.png")
            print(f"wrote {(args.out / 'stability_region.png').resolve()}")
        print(f"wrote {write_json(args.out / 'margins.json', results, indent=1)}")
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
