"""Fixtures of the object tests."""

import pytest

from grasp_env.objects import catalogue


@pytest.fixture()
def cache_dir(tmp_path, monkeypatch):
    """An empty decomposition cache and empty in-process caches."""
    directory = tmp_path / "cache"
    monkeypatch.setenv("PYRAMID_GRASP_CACHE", str(directory))
    catalogue._load_user_mesh.cache_clear()
    yield directory
    catalogue._load_user_mesh.cache_clear()
