"""An open cup, the concave user mesh of the grasp-hint and task tests (the ``cup`` fixture,
tests/grasp_env/conftest.py)."""

import numpy as np
import trimesh

CUP = {"outer": 0.045, "wall": 0.004, "height": 0.09}


def open_cup(outer=0.045, wall=0.004, height=0.09, bottom=0.004, sections=32) -> trimesh.Trimesh:
    """A thick-walled tube standing upright on its bottom (256 faces): too wide for the jaws
    as a whole, but its rim fits them."""
    inner = outer - wall
    profile = [[0, 0], [outer, 0], [outer, height], [inner, height], [inner, bottom], [0, bottom]]
    return trimesh.creation.revolve(np.array(profile), sections=sections)


def cup_cache(tmp_path_factory) -> str:
    """The decomposition cache the ``cup`` fixture fills, for a test that loads its file again."""
    return str(tmp_path_factory.getbasetemp() / "hulls")
