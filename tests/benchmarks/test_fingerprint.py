"""benchmarks.fingerprint: the code, a mesh with the files it names, a plug-in's sources."""

import pytest

from benchmarks import fingerprint

OBJ = """mtllib cup.mtl
v 0 0 0
v 1 0 0
v 0 1 0
vt 0 0
vt 1 0
vt 0 1
usemtl skin
f 1/1 2/2 3/3
"""


def test_code_fingerprint_follows_the_files(tmp_path, monkeypatch):
    assert fingerprint.code_fingerprint() == fingerprint.code_fingerprint()
    import agents
    import grasp_env
    import grasp_env.paths

    copy = tmp_path / "tree"
    for name in ("agents", "grasp_env", "assets"):
        (copy / name).mkdir(parents=True)
        (copy / name / "a.txt").write_text(name)
    monkeypatch.setattr(agents, "__file__", str(copy / "agents" / "__init__.py"))
    monkeypatch.setattr(grasp_env, "__file__", str(copy / "grasp_env" / "__init__.py"))
    monkeypatch.setattr(grasp_env.paths, "assets_dir", lambda: copy / "assets")
    before = fingerprint.code_fingerprint()
    (copy / "assets" / "a.txt").write_text("changed weights")
    assert fingerprint.code_fingerprint() != before


@pytest.fixture
def textured(tmp_path):
    folder = tmp_path / "meshes"
    (folder / "tex").mkdir(parents=True)
    (folder / "cup.obj").write_text(OBJ)
    (folder / "cup.mtl").write_text("newmtl skin\nKd 1 1 1\nmap_Kd -s 1 1 1 tex/skin.png\n"
                                    "bump tex/bump.png\n")
    (folder / "tex" / "skin.png").write_bytes(b"png one")
    return folder


def test_a_mesh_is_hashed_with_its_mtl_and_textures(textured):
    files = fingerprint.mesh_files(textured / "cup.obj")
    assert [f.relative_to(textured).as_posix() for f in files] == [
        "cup.obj", "cup.mtl", "tex/skin.png", "tex/bump.png"]  # bump named, missing
    before = fingerprint.object_digest(str(textured / "cup.obj"))
    for change in (lambda: (textured / "tex" / "skin.png").write_bytes(b"png two"),
                   lambda: (textured / "tex" / "bump.png").write_bytes(b"now present"),
                   lambda: (textured / "cup.mtl").write_text("newmtl skin\nKd 1 0 0\n"),
                   lambda: (textured / "cup.obj").write_text(OBJ + "v 0 0 1\n")):
        change()
        after = fingerprint.object_digest(str(textured / "cup.obj"))
        assert after != before
        before = after


def test_the_same_files_elsewhere_have_the_same_digest(textured, tmp_path):
    import shutil

    other = shutil.copytree(textured, tmp_path / "elsewhere")
    assert (fingerprint.object_digest(str(other / "cup.obj"))
            == fingerprint.object_digest(str(textured / "cup.obj")))


def test_catalogue_and_generated_objects_are_covered_by_the_code():
    assert fingerprint.object_digest("flashlight") is None
    assert fingerprint.object_digest("ycb:024_bowl") is None
    assert fingerprint.object_digest("gen:3") is None


def test_a_plugin_is_hashed_with_the_modules_of_its_package_it_imports(tmp_path, monkeypatch):
    package = tmp_path / "my_pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "helpers.py").write_text("SIZE = 50.0\n")
    (package / "unrelated.py").write_text("X = 1\n")
    (package / "agent.py").write_text(
        "from agents import SearchAgent\nfrom .helpers import SIZE\n\n\n"
        "class MyAgent(SearchAgent):\n    def search(self, obs):\n        raise RuntimeError\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    before = fingerprint.agent_digest("my_pkg.agent:MyAgent")
    files = {p.name for p in fingerprint.plugin_sources(
        __import__("my_pkg.agent", fromlist=["MyAgent"]).MyAgent)}
    assert files == {"__init__.py", "agent.py", "helpers.py"}
    (package / "unrelated.py").write_text("X = 2\n")
    assert fingerprint.agent_digest("my_pkg.agent:MyAgent") == before
    (package / "helpers.py").write_text("SIZE = 60.0\n")
    assert fingerprint.agent_digest("my_pkg.agent:MyAgent") != before


def test_built_in_agents_have_no_own_digest():
    assert fingerprint.agent_digest("pyramid-3") is None
    assert fingerprint.agent_digest("global") is None


def test_package_versions_name_what_results_depend_on():
    versions = fingerprint.package_versions()
    for name in ("python", "mujoco", "numpy", "numba", "torch", "opencv-python-headless"):
        assert versions[name], name
    assert versions["renderer"]  # e.g. "4.5 (Compatibility Profile) Mesa 22.3.6 | llvmpipe"
    assert versions["libc"].startswith("glibc")


def _pins() -> dict[str, str]:
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    pins = {}
    for line in (root / "constraints.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version, f"constraints.txt: {line!r} is not an exact pin"
            pins[name.lower().replace("_", "-")] = version
    return pins


def test_constraints_pin_every_dependency_and_every_versioned_package():
    import re
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    wanted = list(project["dependencies"])
    for extra in ("test", "ray"):
        wanted += project["optional-dependencies"][extra]
    pins = _pins()
    for requirement in wanted:
        name = re.split(r"[<>=!~\[ ;]", requirement, maxsplit=1)[0].lower().replace("_", "-")
        assert name in pins, f"{name} is not pinned in constraints.txt"
    for name in fingerprint.PACKAGES:
        assert name in pins, f"{name} (versioned in results) is not pinned"
    assert pins["torch"].startswith("2.13.0")


def test_a_distribution_on_a_new_search_path_is_versioned(tmp_path, monkeypatch):
    # The distribution lookups are cached per search path: a path added later is read anew.
    assert fingerprint._distribution_version("fakemod_fp") == "stdlib"
    info = tmp_path / "fake_fp-1.2.3.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-fp\nVersion: 1.2.3\n")
    (info / "top_level.txt").write_text("fakemod_fp\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert fingerprint._distribution_version("fakemod_fp") == "fake-fp 1.2.3"


@pytest.mark.slow
def test_the_renderer_is_asked_once_beside_other_work(monkeypatch):
    import subprocess

    monkeypatch.setattr(fingerprint, "_renderer_answer", fingerprint._UNASKED)
    monkeypatch.setattr(fingerprint, "_renderer_query", None)
    fingerprint.ask_renderer()  # returns at once: the child answers later
    child = fingerprint._renderer_query
    assert isinstance(child, subprocess.Popen)
    fingerprint.ask_renderer()
    assert fingerprint._renderer_query is child  # one question, not two
    answer = fingerprint.renderer_version()
    assert answer and "|" in answer and child.returncode == 0
    assert fingerprint.renderer_version() == answer and fingerprint._renderer_query is None
    fingerprint.ask_renderer()
    assert fingerprint._renderer_query is None  # answered: nothing more is asked
