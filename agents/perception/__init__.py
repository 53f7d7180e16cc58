"""What the evaluators see: the 7-channel map of a frame and a patch per rectangle.

* :mod:`~agents.perception.spec`: channels, patch size, feature length, normalisation;
* :mod:`~agents.perception.channels`: :func:`channel_map` of one RGB-D frame;
* :mod:`~agents.perception.patches`: the reference patch path and :func:`patch_features`;
* :mod:`~agents.perception.fast_patches`: the compiled batch path (``fast=True``);
* :mod:`~agents.perception.sampling`: the grid rules both paths share;
* ``channel_kernel``, ``patch_kernel``: their numba loops.
"""
