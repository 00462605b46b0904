"""Hardware in the loop, simulated (``python -m fluidroll_env.hil``): the env in real time at its control period,
the policy in a separate process (the C export behind a tiny ``main``) or on a board at the end of a serial line,
one line each way per step, the round-trip latency of every step measured, faults turned into a safe stop.
"""

from .cli import fed_back_env_kwargs, main
from .harness import HIL_SCHEMA, HILResult, latency_histogram, latency_summary, parse_answer, run_hil
from .links import LinkFault, ProcessLink, SerialLink

__all__ = ["main", "run_hil", "HILResult", "latency_summary", "latency_histogram", "parse_answer", "LinkFault",
           "ProcessLink", "SerialLink", "fed_back_env_kwargs", "HIL_SCHEMA"]
