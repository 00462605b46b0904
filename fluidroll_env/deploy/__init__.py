"""Deployment: a trained policy taken to the robot's microcontroller.

* `export`: ``python -m fluidroll_env.export``, a policy (trained agent, ``pd``, ``pd-raw``) to ONNX,
  TorchScript or dependency-free C, with its manifest and footprint;
* `hil`: ``python -m fluidroll_env.hil``, hardware in the loop, simulated: the env in real time
  against a separate policy process (or a board on a serial line), with the latency measured.

The layer sits above `fluidroll_env.studies`: it reads trained agents and runs envs and controllers.
"""
