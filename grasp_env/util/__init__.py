"""The bottom layer: utilities that grasp_env, agents, benchmarks and tools all use.

* :mod:`grasp_env.util.files`: atomic writes, output folder checks and locks;
* :mod:`grasp_env.util.backends`: one task per scene on local processes or Ray;
* :mod:`grasp_env.util.threads`: the thread policy of searches (torch, numba, OpenCV);
* :mod:`grasp_env.util.kernel_cache`: where numba keeps the compiled kernels.

Command-line parsing from config dataclasses lives in :mod:`grasp_env.cli` for now. These
modules import nothing from the rest of the project (``tests/test_layout.py``), and this
package imports none of them: each loads only what it is asked for.
"""
