"""Learning the evaluator from the simulator: labelled grasps, shards, training, Cornell I/O.

* :mod:`~agents.learning.dataset`: label grasp rectangles by executing them in the env
  (``python -m agents.dataset``);
* :mod:`~agents.learning.shards`: the resumable on-disk dataset;
* :mod:`~agents.learning.sae_training`: pre-training and fine-tuning of the SAE;
* :mod:`~agents.learning.train`: the training command and its report (``python -m agents.train``);
* :mod:`~agents.learning.cornell`: the Cornell grasping dataset layout, read and written.
"""
