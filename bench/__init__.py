"""The CHOREO paper's experiments on this project's stack (``skillmotion bench``), and speed benchmarks.

Installed as ``skillmotion_bench``; the ``bench_*.py`` scripts here print measured figures.
"""
