"""Fixtures shared by the env's test folders: a concave user mesh, decomposed once."""

import pytest

from grasp_env.objects import load_object
from tests.grasp_env.cup import CUP, cup_cache, open_cup


@pytest.fixture(scope="session")
def cup(tmp_path_factory):
    """The open cup as a user mesh file, loaded: CoACD splits it once a session (~10 s); the
    tests that use it are one xdist group (tests/conftest.py), so it is split once in all."""
    path = tmp_path_factory.mktemp("cup") / "cup.obj"
    open_cup(**CUP).export(path)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("PYRAMID_GRASP_CACHE", cup_cache(tmp_path_factory))
        return load_object(str(path))
