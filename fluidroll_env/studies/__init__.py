"""The studies: what is built on the envs and the controllers to measure and show them.

`evaluation` benchmarks controllers on the same seeded episodes (``evaluate.py``) and `report`
writes its tables and figures; `recording`, `video` and `replay` turn one episode of several
controllers into videos and an offline replay page; `paper` reruns the paper's study.
"""
