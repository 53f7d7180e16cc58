"""Agent registry: built-in names, ``module:Class`` strings and entry-point plug-ins.

Third-party agents register under the entry-point group ``pyramid_grasp.agents``::

    [project.entry-points."pyramid_grasp.agents"]
    my-agent = "my_package.agents:MyAgent"
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import os
import re
import sys
from importlib.metadata import entry_points
from pathlib import Path

from agents.search.base import SearchAgent
from agents.search.cascade import CascadeSearch
from agents.search.dense import DenseAgent
from agents.search.global_search import GlobalSearch
from agents.search.pyramid import PyramidSearch
from agents.search.random_agent import RandomAgent
from agents.search.specs import parse_agent_spec

ENTRY_POINT_GROUP = "pyramid_grasp.agents"

BUILTIN_AGENTS: dict[str, type[SearchAgent]] = {
    "global": GlobalSearch,
    "cascade": CascadeSearch,
    "dense": DenseAgent,
    "pyramid": PyramidSearch,
    "random": RandomAgent,
}

# "pyramid-3" is shorthand for make("pyramid", layers=3).
_PYRAMID_LAYERS = re.compile(r"pyramid-(\d+)")


def _plugins() -> dict:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def available() -> list[str]:
    """Names :func:`make` accepts (besides ``pyramid-N`` and ``module:Class`` strings)."""
    return sorted(set(BUILTIN_AGENTS) | set(_plugins()))


def _check_agent_class(obj, source: str) -> type[SearchAgent]:
    if not (isinstance(obj, type) and issubclass(obj, SearchAgent)):
        raise ValueError(f"{source} resolves to {obj!r}, which is not a SearchAgent subclass")
    return obj


def _import_class(spec: str) -> type[SearchAgent]:
    """``module:Class`` (importable, or a module in the current directory) or
    ``path/to/file.py:Class``."""
    module_name, _, attribute = spec.rpartition(":")
    if not module_name or not attribute:
        raise ValueError(f"agent import string must be 'module:Class' or 'file.py:Class', "
                         f"got {spec!r}")
    if module_name.endswith(".py") or os.sep in module_name or "/" in module_name:
        obj = _import_file(module_name, spec)
    else:
        obj = _import_module(module_name, spec)
    for part in attribute.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"agent {spec!r}: {module_name!r} has no attribute {attribute!r}")
        obj = getattr(obj, part)
    return _check_agent_class(obj, f"agent {spec!r}")


def _import_module(module_name: str, spec: str):
    """Import ``module_name``; a module of the current directory is found too (a script run
    as ``python benchmarks/x.py`` has the script's folder on ``sys.path``, not the cwd)."""
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as error:
        top = module_name.split(".")[0]
        cwd = os.getcwd()
        if error.name != top or cwd in sys.path or "" in sys.path:
            raise ValueError(f"cannot import module {module_name!r} of agent {spec!r}: "
                             f"{error}") from error
        sys.path.insert(0, cwd)
        try:
            return importlib.import_module(module_name)
        except ImportError as retry_error:
            sys.path.remove(cwd)
            raise ValueError(f"cannot import module {module_name!r} of agent {spec!r} (looked "
                             f"on sys.path and in {cwd}): {retry_error}") from retry_error
    except ImportError as error:
        raise ValueError(
            f"cannot import module {module_name!r} of agent {spec!r}: {error}"
        ) from error
    except Exception as error:  # a syntax error or a failing statement of the plug-in
        raise ValueError(f"agent {spec!r}: module {module_name!r} fails to import: "
                         f"{_one_line(error)}") from error


def _import_file(path_text: str, spec: str):
    """Load a plug-in from its file, once per resolved path (as its own module)."""
    path = Path(path_text).expanduser().resolve()
    if path.suffix != ".py" or not path.is_file():
        raise ValueError(f"agent {spec!r}: {path_text!r} is not a Python file")
    name = "pyramid_grasp_plugin_" + re.sub(r"\W", "_", str(path))
    if name in sys.modules:
        return sys.modules[name]
    module_spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module  # dataclasses and pickling look the module up by name
    # The plug-in's folder goes on sys.path, as a script's does, so that it can import its
    # sibling modules (at import time or later, inside search) as ``module:Class`` can.
    folder = str(path.parent)
    if folder not in sys.path:
        sys.path.insert(0, folder)
    try:
        module_spec.loader.exec_module(module)
    except Exception as error:
        del sys.modules[name]
        raise ValueError(f"agent {spec!r}: {path} fails to import: "
                         f"{_one_line(error)}") from error
    return module


def _one_line(error: BaseException) -> str:
    """``Type: message`` of a plug-in's import error, on one line."""
    return " ".join(f"{type(error).__name__}: {error}".split())


def resolve(name: str) -> type[SearchAgent]:
    """Agent class of a built-in name, a ``module:Class`` string or an entry-point name."""
    if not isinstance(name, str):
        raise ValueError(f"agent name must be a string, got {name!r}")
    if name in BUILTIN_AGENTS:
        return BUILTIN_AGENTS[name]
    if ":" in name:
        return _import_class(name)
    plugins = _plugins()
    if name in plugins:
        try:
            obj = plugins[name].load()
        except (ImportError, AttributeError) as error:
            raise ValueError(f"entry point {name!r} ({plugins[name].value}) fails to load: "
                             f"{error}") from error
        return _check_agent_class(obj, f"entry point {name!r}")
    raise ValueError(
        f"unknown agent {name!r}; available: {', '.join(available())} "
        "(also 'pyramid-N' and 'module:Class')"
    )


def agent_class(name: str) -> type[SearchAgent]:
    """The class :func:`make` builds for ``name`` (``pyramid-N`` included)."""
    if isinstance(name, str) and _PYRAMID_LAYERS.fullmatch(name):
        return PyramidSearch
    return resolve(name)


def evaluator_choices(option: str | None = None) -> dict[str, str]:
    """The evaluators an ``--evaluator`` option names, per stage (``main``, ``cascade``).

    ``option`` is None (the default size), a size (``"paper"``, ``"small"``: that size's
    main network and its own cascade first stage), a weight file (the main evaluator; the
    first stage stays the default size's) or ``main=X,cascade=Y`` with X, Y sizes or files
    (either may be left out: main then is the default size, cascade as above). Names are
    checked here, files when an agent loads them.
    """
    from agents.evaluators.sae import DEFAULT_SIZE, EVALUATOR_SIZES, STAGES

    if option is None:
        option = DEFAULT_SIZE
    if not isinstance(option, str) or not option.strip():
        raise ValueError(f"--evaluator must be a size ({', '.join(EVALUATOR_SIZES)}), a weight "
                         f"file or main=X,cascade=Y, got {option!r}")
    if "=" not in option:
        choices = {"main": option}
    else:
        choices = {}
        for item in option.split(","):
            stage, _, value = item.partition("=")
            if stage not in STAGES or not value or stage in choices:
                raise ValueError(f"--evaluator {option!r}: bad part {item!r} (want main=X and/or "
                                 "cascade=Y, each once, X and Y sizes or weight files)")
            choices[stage] = value
    choices.setdefault("main", DEFAULT_SIZE)
    choices.setdefault("cascade",
                       choices["main"] if choices["main"] in EVALUATOR_SIZES else DEFAULT_SIZE)
    return choices


def evaluator_kwargs(name: str, option: str | None = None) -> dict:
    """:func:`make` arguments that give agent ``name`` the evaluators of ``--evaluator
    option`` (:func:`evaluator_choices`): ``evaluator=`` for the built-in grid agents,
    ``coarse_evaluator=`` too for the cascade, nothing for agents that take no evaluator
    (``random``, plug-ins)."""
    from agents.search.grid_agent import GridSearchAgent

    choices = evaluator_choices(option)
    cls = agent_class(name)
    if not issubclass(cls, GridSearchAgent):
        return {}
    kwargs = {"evaluator": choices["main"]}
    if issubclass(cls, CascadeSearch):
        kwargs["coarse_evaluator"] = choices["cascade"]
    return kwargs


def make(name: str, hand=None, **kwargs) -> SearchAgent:
    """Build an agent by name; ``kwargs`` go to its constructor, ``hand`` (the hand it
    grasps with: a :class:`grasp_env.hand.HandGeometry` or ``info["hand"]``'s numbers;
    None: the reference hand until one is set) to :meth:`SearchAgent.set_hand`.

    Examples: ``make("global")``, ``make("pyramid", layers=2)``, ``make("pyramid-3")``,
    ``make("pyramid-3", hand=env.unwrapped.hand)``,
    ``make("random", seed=1)``, ``make("my_pkg.agents:MyAgent")``,
    ``make("cascade", evaluator="small")`` (the grid agents' ``evaluator``: ``"paper"``,
    the default, ``"small"``, a weight file or an Evaluator object), and any spec the
    commands' ``--agents`` take (:mod:`agents.search.specs`), e.g.
    ``make("pyramid-3:evaluator=cnn")``.
    """
    if isinstance(name, str) and "=" in name:  # a command's spec: "pyramid-3:evaluator=cnn"
        name, spec_kwargs = parse_agent_spec(name)
        both = sorted(set(spec_kwargs) & set(kwargs))
        if both:
            raise ValueError(f"agent {name!r}: {', '.join(both)} given both in the spec and "
                             "as keyword arguments")
        kwargs = spec_kwargs | kwargs
    agent = _build(name, **kwargs)
    if hand is not None:
        set_hand = getattr(agent, "set_hand", None)
        if set_hand is None:
            raise ValueError(f"agent {name!r} takes no hand (it has no set_hand method)")
        set_hand(hand)
    return agent


def hand_agent(agent, hand) -> None:
    """Give ``agent`` the env's ``hand`` (``info["hand"]``) when it takes one: what every
    runner does after ``env.reset``, so that no user wires the hand by hand."""
    set_hand = getattr(agent, "set_hand", None)
    if set_hand is not None and hand is not None:
        set_hand(hand)


def _build(name: str, **kwargs) -> SearchAgent:
    match = _PYRAMID_LAYERS.fullmatch(name) if isinstance(name, str) else None
    if match:
        if "layers" in kwargs:
            raise ValueError(f"agent {name!r} already fixes layers; drop layers={kwargs['layers']}")
        cls, kwargs = PyramidSearch, {"layers": int(match.group(1)), **kwargs}
    else:
        cls = resolve(name)
    _check_arguments(name, cls, kwargs)
    try:
        return cls(**kwargs)
    except TypeError as error:  # an argument passed on (**kwargs) to a class that lacks it
        if "unexpected keyword argument" not in str(error):  # a bug, not a bad argument name
            raise
        raise ValueError(f"agent {name!r} does not take these arguments: {error}") from None


def _check_arguments(name: str, cls: type, kwargs: dict) -> None:
    """Refuse arguments ``cls`` does not take (an unknown name, a missing required one, any
    at all for a class without ``__init__``) before building it, so that a TypeError raised
    inside the constructor stays the bug it is."""
    try:
        signature = inspect.signature(cls)
    except (TypeError, ValueError):  # no signature to read (a C type): let the call decide
        return
    try:
        signature.bind(**kwargs)
    except TypeError as error:
        variadic = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
        taken = ", ".join(p.name for p in signature.parameters.values() if p.kind not in variadic)
        raise ValueError(f"agent {name!r} does not take these arguments: {error} (it takes: "
                         f"{taken or 'no arguments'})") from None
