"""Learning the evaluator from the simulator: labelled grasps, shards, training, Cornell I/O.

* :mod:`~agents.learning.dataset`: label grasp rectangles by executing them in the env
  (``python -m agents.dataset``);
* :mod:`~agents.learning.shards`: the resumable on-disk dataset;
* :mod:`~agents.learning.trainer`: the training skeleton every model shares (scene splits,
  the checks before work); :mod:`~agents.learning.metrics`: the figures of every report and the
  "nothing graspable" threshold;
* the models: :mod:`~agents.learning.train` (the SAE, its report, and the command
  ``python -m agents.train --model sae|cnn|dense``), :mod:`~agents.learning.sae_training`,
  :mod:`~agents.learning.cnn_training`, :mod:`~agents.learning.dense_training`;
* :mod:`~agents.learning.cornell`: the Cornell grasping dataset layout, read and written.
"""
