"""Objects: the catalogue, the paper's builders, mesh loading and grasp hints.

* :mod:`~grasp_env.objects.catalogue`: :func:`load_object` by name or mesh path;
* :mod:`~grasp_env.objects.paper`: the paper's six objects as a table of builders;
* :mod:`~grasp_env.objects.meshes`: mesh files, validation, convex decomposition;
* :mod:`~grasp_env.objects.grasp_hints`: known-good grasps from the geometry;
* :mod:`~grasp_env.objects.visuals`: how objects look (visual meshes, materials, textures);
* :mod:`~grasp_env.objects.generated`: seeded procedural objects, ``"gen:<seed>"`` to test
  and ``"gen-train:<seed>"`` to train on (their shapes in
  :mod:`~grasp_env.objects.generated_families`);
* :mod:`~grasp_env.objects.splits`: the train / test split and object specs
  (:func:`resolve_objects`, :func:`split_of`).
"""

from grasp_env.objects.catalogue import (
    DEFAULT_DENSITY,
    PAPER_OBJECTS,
    YCB_OBJECTS,
    YCB_PREFIX,
    ObjectModel,
    footprint,
    list_objects,
    load_object,
)
from grasp_env.objects.grasp_hints import GraspHint
from grasp_env.objects.meshes import ObjectLoadError
from grasp_env.objects.splits import (
    SPLITS,
    TEST_OBJECTS,
    TRAIN_OBJECTS,
    resolve_objects,
    split_of,
)
from grasp_env.objects.visuals import Material, VisualMesh

__all__ = [
    "DEFAULT_DENSITY",
    "PAPER_OBJECTS",
    "SPLITS",
    "TEST_OBJECTS",
    "TRAIN_OBJECTS",
    "YCB_OBJECTS",
    "YCB_PREFIX",
    "GraspHint",
    "Material",
    "ObjectLoadError",
    "ObjectModel",
    "VisualMesh",
    "footprint",
    "list_objects",
    "load_object",
    "resolve_objects",
    "split_of",
]
