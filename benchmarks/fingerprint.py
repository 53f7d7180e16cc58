"""What a run's results depend on, as digests: the code and assets, each user mesh with the
files it names (MTL, textures), each plug-in agent's own source, the packages' versions.

A resumed run compares these with the ones its ``results.json`` recorded and refuses to mix
runs of other inputs (:mod:`benchmarks.results`). Catalogue objects (``flashlight``,
``ycb:*``) and generated ones (``gen:<seed>``) are made from the code and assets, so the
code digest covers them; built-in agents likewise.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import inspect
import json
import os
import platform
import re
import subprocess
import sys
import sysconfig
from importlib import metadata
from pathlib import Path

import grasp_env

# The benchmark modules that decide what a run does and records (the rest only report).
RUN_RULES = ("compare_search.py", "agent_specs.py", "single_object.py", "clutter_rounds.py")
# Distributions whose version can change a recorded run (physics, rendering, maths, the
# networks, mesh loading and decomposition); a resume under other versions is refused.
PACKAGES = ("mujoco", "numpy", "numba", "llvmlite", "torch", "opencv-python-headless",
            "gymnasium", "trimesh", "coacd", "scipy", "shapely", "fast-simplification")
# MTL statements naming a file (the file is the statement's last word; options come first).
_MTL_FILE_STATEMENTS = ("map_", "bump", "disp", "decal", "norm", "refl")


def _digest_files(files: list[tuple[str, Path]]) -> str:
    digest = hashlib.sha256()
    for name, path in files:
        digest.update(name.encode() + b"\0")
        digest.update(path.read_bytes() if path.is_file() else b"\0missing\0")
    return digest.hexdigest()


def code_fingerprint() -> str:
    """SHA-256 of the packages, assets and run rules (:data:`RUN_RULES`) a run depends on
    (their files, by path and bytes).

    Any change there (code, evaluator weights, meshes, scene) can change a recorded run, so a
    resumed run refuses results with another fingerprint rather than mixing them.
    """
    import agents
    from grasp_env.paths import assets_dir

    folders = {"agents": Path(agents.__file__).resolve().parent,
               "grasp_env": Path(grasp_env.__file__).resolve().parent,
               "assets": assets_dir().resolve()}
    files = [(f"{label}/{path.relative_to(folder).as_posix()}", path)
             for label, folder in folders.items() for path in sorted(folder.rglob("*"))
             if path.is_file() and "__pycache__" not in path.parts]
    here = Path(__file__).resolve().parent
    files += [(f"benchmarks/{name}", here / name) for name in RUN_RULES]
    return _digest_files(files)


def mesh_files(path: str | Path) -> list[Path]:
    """A mesh file and the files it names: an OBJ's ``mtllib`` files and, in those, every
    texture (``map_Kd`` and the like), resolved as the loader resolves them (beside the file
    that names them). Files named but missing are listed too (their absence is part of
    what the mesh looks like)."""
    path = Path(path)
    files = [path]
    if path.suffix.lower() != ".obj" or not path.is_file():
        return files
    for line in path.read_text(errors="replace").splitlines():
        words = line.split()
        if words[:1] == ["mtllib"]:
            for name in words[1:]:
                mtl = path.parent / name
                files.append(mtl)
                if mtl.is_file():
                    files += [mtl.parent / statement.split()[-1]
                              for statement in mtl.read_text(errors="replace").splitlines()
                              if statement.strip().startswith(_MTL_FILE_STATEMENTS)
                              and len(statement.split()) > 1]
    return list(dict.fromkeys(files))


def object_digest(name: str) -> str | None:
    """SHA-256 of a mesh-path object's files (:func:`mesh_files`, by name relative to the
    mesh and bytes); None for a catalogue or generated object (the code digest covers it)."""
    from grasp_env.objects.meshes import MESH_SUFFIXES

    if name in grasp_env.list_objects() or name.startswith("gen:"):
        return None
    path = Path(name).expanduser()
    if path.suffix.lower() not in MESH_SUFFIXES:
        return None
    base = path.parent
    return _digest_files([(_relative(f, base), f) for f in mesh_files(path)])


def object_collision(name: str) -> str | None:
    """How a mesh-path object's collision pieces were made and their digest
    (:attr:`~grasp_env.objects.catalogue.ObjectModel.collision`, loading it: a decomposition
    cached on disk is read, not redone); None for a catalogue or generated object."""
    if object_digest(name) is None:
        return None
    return grasp_env.load_object(name).collision


def _relative(path: Path, base: Path) -> str:
    try:
        return path.relative_to(base).as_posix()
    except ValueError:
        return path.as_posix()


def plugin_sources(cls: type) -> list[Path]:
    """The source files of a plug-in agent class: its module, its packages' ``__init__``
    files and, followed through their imports, every module of the same top-level package
    (or the same folder, for a top-level module) and every module it imports from outside
    the project, the standard library and the installed distributions (a helper on
    ``PYTHONPATH``, say), transitively. Empty for the project's own agents (the code digest
    covers them)."""
    return _plugin_imports(cls)[0]


def _plugin_imports(cls: type) -> tuple[list[Path], set[str], list[str]]:
    """:func:`plugin_sources`, the top-level names of installed distributions the sources
    import, and the imports that resolve to no file (not followed)."""
    module = sys.modules.get(cls.__module__)
    source = inspect.getsourcefile(module) if module is not None else None
    if source is None:
        return [], set(), []
    source = Path(source).resolve()
    if _in_project(source):
        return [], set(), []
    top = cls.__module__.split(".")[0]
    seen: dict[Path, None] = {}
    installed: set[str] = set()
    missing: list[str] = []
    pending = [(cls.__module__, source)]
    while pending:
        name, file = pending.pop()
        if file in seen:
            continue
        seen[file] = None
        package = name if file.name == "__init__.py" else name.rpartition(".")[0]
        parents = [".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)]
        imports = [(p, True) for p in parents] + _imported_modules(file, package)
        for target, required in imports:  # parents run first
            ours = target.split(".")[0] == top or (top == cls.__module__
                                                   and _beside(target, file))
            found = _module_file(target)
            if found is None:
                if required and not ours and not _resolvable(target):
                    missing.append(target)
                continue
            if _in_project(found):
                continue
            if ours or not _installed(found):
                pending.append((target, found))
            elif target.split(".")[0] not in sys.stdlib_module_names:
                installed.add(target.split(".")[0])
    return sorted(seen), installed, sorted(set(missing))


def _imported_modules(file: Path, package: str) -> list[tuple[str, bool]]:
    """``(module, required)`` for every import in ``file``; ``required`` is false for the
    names of ``from X import a`` (``X.a`` may be an attribute, not a module)."""
    try:
        tree = ast.parse(file.read_text(errors="replace"))
    except SyntaxError:
        return []
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [(alias.name, True) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".") if package else []
                parts = parts[: len(parts) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            if base:
                names.append((base, True))
                names += [(f"{base}.{alias.name}", False) for alias in node.names]
    return names


def _beside(target: str, file: Path) -> bool:
    """A top-level plug-in module's import of a module in its own folder."""
    return "." not in target and (file.parent / f"{target}.py").is_file()


def _module_file(name: str) -> Path | None:
    """The file a module is loaded from (source or extension), None for a built-in or a
    module that cannot be found."""
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError, AttributeError):
        return None
    if spec is None or not spec.origin or not Path(spec.origin).is_file():
        return None
    return Path(spec.origin).resolve()


def _resolvable(name: str) -> bool:
    """A module that exists without a file of its own (built in, or a namespace package)."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError, AttributeError):
        return False


def _in_project(path: Path) -> bool:
    import agents

    return any(folder in path.parents for folder in (
        Path(agents.__file__).resolve().parent, Path(grasp_env.__file__).resolve().parent))


@functools.cache
def _installed_roots() -> tuple[Path, ...]:
    paths = sysconfig.get_paths()
    roots = {Path(paths[k]).resolve() for k in ("stdlib", "platstdlib", "purelib", "platlib")
             if k in paths}
    roots |= {Path(p).resolve() for p in sys.path if Path(p).name in ("site-packages",
                                                                      "dist-packages")}
    return tuple(sorted(roots))


def _installed(path: Path) -> bool:
    """Part of the standard library or an installed distribution (versioned elsewhere)."""
    return any(root in path.parents for root in _installed_roots())


MAX_BESIDE_BYTES = 64 * 2**20
"""Files beside a plug-in larger than this are listed, not hashed (declare them in
``dependencies()`` or name them in the spec to hash them)."""


def agent_inputs(spec: str, agent=None) -> tuple[dict[str, str], list[str]]:
    """What an agent spec's runs depend on beyond the code digest, ``{file or distribution:
    SHA-256 or version}``, and what it may depend on that is not followed (to list, with a
    warning).

    Hashed: a plug-in's sources (:func:`plugin_sources`, named relative to their common
    folder), the non-Python files beside them that a string literal of theirs names (its
    data: ``HERE / "conf.json"``, weights; up to :data:`MAX_BESIDE_BYTES` each;
    ``beside/NAME``; a log or a result beside a plug-in in the working directory is no
    input of it), every file or folder a spec argument
    names (``pyramid-3:evaluator=W.pt``) and every path the built ``agent``'s
    :meth:`~agents.search.base.SearchAgent.dependencies` returns (by the path given); the
    version of every installed distribution the sources import (``package NAME``). Not
    followed: imports that resolve to no file, files beside it over the size limit; files in
    folders beside it and files a plug-in opens by a computed name (or a glob) are not seen
    at all (declare them in ``dependencies()``). Empty for a built-in agent naming no file.
    """
    from agents.search.registry import agent_class
    from benchmarks.agent_specs import parse_agent_spec

    name, kwargs = parse_agent_spec(spec)
    sources, installed, missing = _plugin_imports(agent_class(name))
    unfollowed = [f"import {m} (no file found)" for m in missing]
    files: list[tuple[str, Path]] = []
    if sources:
        root = Path(*_common_parts(sources))
        files += [(_relative(f, root), f) for f in sources]
    named_in_sources = _string_names(sources)
    for folder in dict.fromkeys(f.parent for f in sources):
        for path in sorted(folder.iterdir()):
            if not path.is_file() or path.suffix in (".py", ".pyc") or path.name.startswith("."):
                continue
            if path.name not in named_in_sources:  # a log, a result: nothing it reads
                continue
            if path.stat().st_size > MAX_BESIDE_BYTES:
                unfollowed.append(f"{path} ({path.stat().st_size / 2**20:.0f} MiB, not hashed)")
            else:
                files.append((f"beside/{path.name}", path))
    named = [v for v in kwargs.values() if isinstance(v, str)]
    declared = _dependencies(spec, agent) if agent is not None else []
    for kind, paths in (("argument", named), ("dependency", declared)):
        for given in paths:
            path = Path(given).expanduser()
            if path.is_file():
                files.append((given, path))
            elif path.is_dir():
                files += [(f"{given}/{f.relative_to(path).as_posix()}", f)
                          for f in sorted(path.rglob("*")) if f.is_file()]
            elif kind == "dependency":
                files.append((given, path))  # hashed as missing: its absence is recorded
    digests = {label: _digest_files([(label, path)]) for label, path in files}
    digests |= {f"package {top}": _distribution_version(top) for top in sorted(installed)}
    return digests, unfollowed


def _string_names(sources: list[Path]) -> set[str]:
    """The file names the string literals of ``sources`` spell (``"conf.json"``,
    ``"data/table.bin"`` gives ``table.bin`` and ``data``; f-strings by their literal
    parts): the files beside a plug-in it can open by name."""
    names: set[str] = set()
    for file in sources:
        try:
            tree = ast.parse(file.read_text(errors="replace"))
        except SyntaxError:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                names.update(re.split(r"[/\\\s]+", node.value.strip()))
    return names


def _dependencies(spec: str, agent) -> list[str]:
    """``agent.dependencies()`` as path strings; ValueError naming the agent if it raises or
    answers anything but a list of paths."""
    try:
        declared = agent.dependencies()
    except Exception as error:  # noqa: BLE001 (a plug-in's bug, said in one line)
        raise ValueError(f"agent {spec!r}: dependencies() raised {type(error).__name__}: "
                         f"{error}") from None
    if not isinstance(declared, list | tuple) or not all(
            isinstance(p, str | os.PathLike) for p in declared):
        raise ValueError(f"agent {spec!r}: dependencies() must return a list of paths, got "
                         f"{declared!r:.80}")
    return [os.fspath(p) for p in declared]


def _distribution_version(top: str) -> str:
    names = _top_level_distributions(tuple(sys.path)).get(top, [])
    versions = []
    for name in names:
        version = _installed_version(name, tuple(sys.path))
        if version is not None:
            versions.append(f"{name} {version}")
    return ", ".join(versions) or "stdlib"


# Both read every installed distribution's metadata (about 1 s and 0.2 s on 2 cores), and a
# benchmark asks them for every agent spec and resume: once per search path per process.
@functools.lru_cache(maxsize=8)
def _top_level_distributions(search_path: tuple[str, ...]) -> dict[str, list[str]]:
    return metadata.packages_distributions()


@functools.lru_cache(maxsize=256)
def _installed_version(name: str, search_path: tuple[str, ...]) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def agent_digest(spec_name: str) -> str | None:
    """One SHA-256 of :func:`agent_inputs` (without a built agent); None for a built-in
    agent that names no file."""
    inputs = agent_inputs(spec_name)[0]
    if not inputs:
        return None
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


def _common_parts(files: list[Path]) -> tuple[str, ...]:
    parts = files[0].parent.parts
    for f in files[1:]:
        common = 0
        for a, b in zip(parts, f.parent.parts, strict=False):
            if a != b:
                break
            common += 1
        parts = parts[:common]
    return parts


# Asked in a child process: a GL context in this one would make forked workers unable to
# render (grasp_env._gl).
_RENDERER_QUERY = """
import mujoco
from OpenGL import GL
context = mujoco.GLContext(16, 16)
context.make_current()
print(GL.glGetString(GL.GL_VERSION).decode(), "|", GL.glGetString(GL.GL_RENDERER).decode())
context.free()
"""


_RENDERER_TIMEOUT_S = 120
_UNASKED = object()
_renderer_query: subprocess.Popen | None = None
_renderer_answer = _UNASKED


def ask_renderer() -> None:
    """Start asking for :func:`renderer_version` in a child process now and return at once,
    so that the question (a second or two: the child imports MuJoCo and makes a GL context)
    overlaps a command's loading instead of adding to it. Calling it again does nothing."""
    global _renderer_query
    if _renderer_query is not None or _renderer_answer is not _UNASKED:
        return
    env = os.environ | {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    if env["MUJOCO_GL"] == "egl":
        env.setdefault("PYOPENGL_PLATFORM", "egl")
    try:
        _renderer_query = subprocess.Popen([sys.executable, "-c", _RENDERER_QUERY],
                                           stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                           stdin=subprocess.DEVNULL, text=True, env=env)
    except OSError:
        _renderer_query = None


def renderer_version() -> str | None:
    """The OpenGL version and renderer MuJoCo renders with here (e.g. ``4.5 (Compatibility
    Profile) Mesa 22.3.6 | llvmpipe (LLVM 15.0.6, 256 bits)``): a system library, not a
    Python package, yet it draws every observation. None if it cannot be asked. Asked once
    per process (the child :func:`ask_renderer` started, if it did)."""
    global _renderer_query, _renderer_answer
    if _renderer_answer is _UNASKED:
        ask_renderer()
        query, _renderer_query = _renderer_query, None
        _renderer_answer = None if query is None else _answer(query)
    return _renderer_answer


def _answer(query: subprocess.Popen) -> str | None:
    try:
        stdout, _ = query.communicate(timeout=_RENDERER_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        query.kill()
        query.communicate()
        return None
    return stdout.strip() or None if query.returncode == 0 else None


def package_versions() -> dict[str, str | None]:
    """The Python version, the C library, the OpenGL renderer (:func:`renderer_version`) and
    each of :data:`PACKAGES`' installed version (None if absent)."""
    versions: dict[str, str | None] = {"python": platform.python_version(),
                                       "libc": " ".join(platform.libc_ver()) or None,
                                       "renderer": renderer_version()}
    for name in PACKAGES:
        versions[name] = _installed_version(name, tuple(sys.path))
    return versions
