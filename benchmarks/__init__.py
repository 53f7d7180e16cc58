"""Scripts a user runs to measure the benchmark: the paper's comparison and speed figures.

``python benchmarks/compare_search.py`` (the main job) and ``python -m benchmarks.NAME``
for the others; see the README for what each prints. Nothing in ``agents`` or
``grasp_env`` imports from here.
"""
