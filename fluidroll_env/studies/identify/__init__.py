"""System identification: fit the model's parameters to measured runs of a robot.

A roboticist records a few runs of a prototype (the motor torque over time and whatever is
measured: the carrier's angle or rate, the pump rod's position, the core's angle) as CSV
files (`measurements`), then

    python -m fluidroll_env.identify run1.csv run2.csv run3.csv \\
        --fit drag_coefficient screw_efficiency injection_line_height rod_mass --out fit/

refuses fields that the equations see only through a combination (`structure`), checks the
files' units (`sanity`), fits those `FluidRollParams` fields by weighted least squares through
the package's own batched simulator (`fit`, `problem`, `solve`), judges whether the fitted model
describes the data (`convergence`), and writes the estimates with standard errors, correlations and an
identifiability check, the figures and the fitted parameter file (`report`): ``fit/params.json``,
which ``train.py``, ``evaluate.py`` and ``python -m fluidroll_env.paper`` take with
``--params-file``, so that every other tool runs on that robot. The Python API is `identify`
(returning an `IdentificationResult`), `read_runs`, `write_runs` and `Run`. The format and the
workflow are documented in docs/identify.md.
"""

from .cli import main
from .fit import IdentificationResult, StructurallyUnidentifiable, identify
from .measurements import CHANNELS, INITIAL_STATE_KEYS, MeasurementError, Run, load_runs, read_runs, write_runs
from .problem import DEFAULT_SIGMA, FITTABLE_INITIAL, IdentificationError
from .report import report_dict, summary_table, write_outputs
from .simulation import simulate

__all__ = [
    "identify", "simulate", "IdentificationResult", "IdentificationError", "StructurallyUnidentifiable", "Run",
    "read_runs", "load_runs",
    "write_runs",
    "MeasurementError", "CHANNELS", "INITIAL_STATE_KEYS", "FITTABLE_INITIAL", "DEFAULT_SIGMA", "report_dict",
    "summary_table", "write_outputs", "main",
]
