"""The evaluator's input: which channels, what patch size, how patches are normalised.

One home for these facts; the channel map (:mod:`agents.perception.channels`), both patch
paths (:mod:`agents.perception.patches`, :mod:`agents.perception.fast_patches`), their
compiled kernels and the evaluators read them from here.
"""

FEATURE_CHANNELS = ("Y", "U", "V", "depth", "normal_x", "normal_y", "normal_z")
PATCH_SIZE = 24
FEATURE_DIM = len(FEATURE_CHANNELS) * PATCH_SIZE * PATCH_SIZE  # 4032

DEPTH_CHANNEL = FEATURE_CHANNELS.index("depth")
NORMAL_CHANNEL = FEATURE_CHANNELS.index("normal_x")  # x, y, z follow

# A resampled depth/normal value needs at least this fraction of valid depth in its support.
MIN_VALID_FRACTION = 0.5

# Normalisation (see agents.perception.patches.normalize_patches).
Y_STD_FLOOR = 0.05
CHROMA_NEUTRAL = 128.0 / 255.0
CHROMA_GAIN = 4.0
DEPTH_SCALE_M = 0.02
