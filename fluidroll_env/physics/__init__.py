"""The physics of the fluid-actuated rolling robot: parameters, equations, integration, the batched simulator.

Layers, each using only those above it in this list: `params` (Table I), `terrain` (the
ground, as the path of the carrier's centre), `settings` (env options and integrator
settings), `kernel_parameters` (the vector the compiled kernels read), `dynamics` (the
right-hand side), `level` (the flat plane's inlined RK4 substeps), `rod` (the pump rod's closed
forms, ideal source and DC motor), `integrate` (zero-order-hold stepping with exact stroke
reversals), `diagnostics` (what a step reports of each robot for the info), `observation` (the state
observation), `hardware` (the prototype's hardware vector), `motor` (the DC motor's step),
`sensors` (readings, noise, the sensor observation), `hardware_state` (the delay line, the
hardware step), `robot_terrains` (the terrain rows of N robots) and `simulator` (N robots,
with snapshots). Nothing here imports the rest of the package but `fluidroll_env.util` (the atomic
writes of parameter files).
"""

from .params import STANDARD_RANDOMIZATION, FluidRollParams, randomization_ranges
from .settings import EnvSettings, IntegratorSettings
from .simulator import FluidRollSimulator, Snapshot
from .terrain import Terrain

__all__ = [
    "FluidRollParams", "EnvSettings", "IntegratorSettings", "FluidRollSimulator", "Snapshot", "Terrain",
    "randomization_ranges", "STANDARD_RANDOMIZATION",
]
