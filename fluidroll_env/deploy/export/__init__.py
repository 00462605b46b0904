"""Exports of a policy: ONNX, TorchScript and C99 for a microcontroller (``python -m fluidroll_env.export``).

    python -m fluidroll_env.export agents/pretrained/ppo-FluidRollPrototype-v0.zip --format onnx c --out exports/ppo
    python -m fluidroll_env.export pd-raw --env FluidRollPrototype-v0 --format c --out exports/pd-raw

A spec (a trained agent or ``pd``/``pd-raw``) becomes a `Program` (`program`), written as a torch
module for ONNX and TorchScript (`graph`) and as one C pair (`c_code`), with ``manifest.json``
(`exporter`); `check` compares an export with the original on recorded test episodes and
`footprint` measures what it costs. docs/export.md walks the whole path.
"""

from .check import RecordedEpisode, max_deviation, record, replay
from .cli import main
from .exporter import FORMATS, LoadedPolicy, export_policy, load_policy
from .footprint import cortex_m4_estimate, footprint, footprint_table
from .program import ExportError, Program, from_pd, from_sb3

__all__ = [
    "main", "FORMATS", "LoadedPolicy", "load_policy", "export_policy", "ExportError", "Program", "from_pd",
    "from_sb3", "RecordedEpisode", "record", "replay", "max_deviation", "footprint", "footprint_table",
    "cortex_m4_estimate",
]
