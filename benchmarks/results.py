"""The one schema of a benchmark's ``results.json``, for single-object and clutter runs alike,
and the checks a resumed run makes before it trusts a file.

``python -m benchmarks.results --doc docs/results_schema.md`` writes the schema's page from
:data:`TOP_LEVEL`, :data:`CONFIG`, :data:`RECORD`, :data:`SINGLE`, :data:`CLUTTER`,
:data:`ATTEMPT` and :data:`INVOCATION` (a test keeps the page current);
``python -m benchmarks.results FILE...`` validates files.

A file is validated whole on load (:func:`load`): every field of every record present, of
its type, nothing else; no record twice; every record's ``digest`` (SHA-256 of the rest)
intact, so a record edited by hand, or copied in from another file with its key changed, is
refused, and the message names the record. :func:`check_resumable` then refuses a file made
under other settings, code, inputs or package versions.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import shlex
import subprocess
import sys
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

SCHEMA_VERSION = 3
"""The one place the version is written. 1: the unversioned files before (clutter records
had ``"object": "pile"``); 2: ``seconds`` was the agent's own report; 3: ``seconds`` is the
benchmark's clock around ``search()``, with ``agent_seconds`` and ``error`` beside it, and
agent failures recorded as runs; the config records the robot and its hand
(docs/results_schema.md has the migration note)."""
SCENES = ("single", "pile", "packed")
ENDINGS = ("cleared", "truncated", "nothing_found", "agent_error", "agent_timeout")
MAX_SEED = 2**32 - 1
"""The largest scene seed (a 32-bit seed, as every seeding library takes)."""


@dataclass(frozen=True)
class Field:
    """One field: its JSON type (``str``, ``int>=0``, ``float>=0``, ``float``, ``bool``,
    ``rectangle`` (5 finite numbers), ``list[str]``, ``list[attempt]``, ``object``, ``seed``,
    ``scene``, ``ending``; a trailing ``?`` allows null) and what it means."""

    type: str
    doc: str
    since: str | None = None
    """Added within this schema version (files written before may lack it): when."""


TOP_LEVEL = {
    "schema_version": Field("int>=0", f"this schema's version, {SCHEMA_VERSION}"),
    "config": Field("object", "what the runs are: the settings, inputs' digests and package "
                    "versions a resume must match (see config)"),
    "invocations": Field("list[invocation]", "every command that wrote this file, oldest "
                         "first (see invocation)"),
    "runs": Field("list[record]", "one record per run: an agent's search and grasp of one "
                  "single-object scene, or its clear-the-table round of one clutter scene"),
    "summary": Field("object", "figures of the runs the latest command reported, "
                     "{agent: {object or scene kind: figures}}; derived, never read back"),
}
CONFIG = {
    "protocol_version": Field("str", "benchmarks.protocol.PROTOCOL_VERSION when written"),
    "suite": Field("str?", "the protocol suite and part (e.g. paper, unseen/randomized), or "
                   "null for a command's own choice"),
    "scene": Field("scene", "single, pile or packed"),
    "objects": Field("list[str]", "the latest command's objects (clutter: what rounds draw "
                     "from)"),
    "n_objects": Field("int>=0?", "objects at the start of a clutter round; null for single"),
    "agents": Field("list[str]", "the latest command's agent specs"),
    "seeds": Field("list[int]", "the latest command's seeds, [start, stop): seeds start to "
                   "stop - 1"),
    "execute": Field("bool", "whether chosen rectangles were executed"),
    "depth_noise": Field("str", "the depth model"),
    "randomize": Field("str", "the randomization preset"),
    "robot": Field("str", "the robot that grasped (grasp_env.robots)"),
    "hand": Field("object", "its hand, as the agents searched with it: sizes and grasp rule "
                  "in metres (grasp_env.hand.HandGeometry.as_dict)"),
    "evaluator": Field("object", "the grid agents' evaluators per stage and the SHA-256 of "
                       "every weight file among them"),
    "fingerprint": Field("object", "code: SHA-256 of the packages, assets and run rules; "
                         "objects: {mesh path: SHA-256 of it and the files it names}; agents: "
                         "{spec: {input: SHA-256}}, the inputs being a plug-in's sources, the "
                         "files beside them, the files its arguments name and its "
                         "dependencies() (and {package NAME: version} of what it imports; see "
                         "benchmarks.fingerprint.agent_inputs); collision: {mesh path: "
                         "'method:digest' of its collision pieces}; unfollowed: {spec: [what the "
                         "fingerprint could not follow]}, warned about; over every object and "
                         "agent this file has runs of"),
    "versions": Field("object", "python, the C library, the OpenGL renderer (Mesa, "
                      "llvmpipe) and the packages results depend on "
                      "(benchmarks.fingerprint.PACKAGES), as installed"),
}
INVOCATION = {
    "command": Field("str", "the command line, shell-quoted"),
    "cwd": Field("str", "the folder it ran in"),
    "git_commit": Field("str?", "the project's git commit (null outside a git checkout)"),
    "git_dirty": Field("bool?", "whether tracked files differed from that commit"),
    "started": Field("str", "UTC start time, ISO 8601"),
    "machine": Field("str", "architecture, CPU count and platform"),
    "threads": Field("object", "the search thread settings (grasp_env.util.threads)"),
    "cpu": Field("object", "the CPU's model and flags, the SIMD pins in force and torch's "
                 "capability (pinned: whether the renderer and torch ran at the pinned "
                 "levels; grasp_env._cpu)", "round 4"),
}
RECORD = {
    "scene": Field("scene", "single, pile or packed (the file's config.scene)"),
    "agent": Field("str", "the agent spec"),
    "seed": Field("seed", f"the scene seed, 0 to {MAX_SEED}"),
    "digest": Field("str", "SHA-256 (hex, 16 characters) of the record's other fields as "
                    "canonical JSON: refuses hand edits"),
}
SINGLE = {
    "object": Field("str", "the object (catalogue name, gen:<seed> or mesh path)"),
    "seconds": Field("float>=0", "search wall time, measured by the benchmark around "
                     "search() (the timeout, for agent_timeout)"),
    "agent_seconds": Field("float>=0?", "the agent's own SearchResult.seconds (null: the "
                           "agent failed)"),
    "evaluations": Field("int>=0", "candidates the evaluator scored, as the agent reports "
                         "(0: the agent failed)"),
    "score": Field("float?", "the chosen rectangle's score (null: none)"),
    "success": Field("bool?", "lifted (null: not executed)"),
    "lift_height": Field("float?", "metres lifted (null: not executed)"),
    "rectangle": Field("rectangle?", "[cx, cy, angle, width, height] (null: nothing found "
                       "or the agent failed)"),
    "failure": Field("str?", "the env's failure reason, nothing_found, agent_error (the agent "
                     "raised or broke the SearchResult contract), agent_timeout, or null"),
    "error": Field("str?", "what the agent did wrong, one line (agent_error, agent_timeout); "
                   "else null"),
    "cornell_correct": Field("bool?", "the rectangle metric's verdict against the env's "
                             "reference rectangles (null: nothing found or the agent failed; "
                             "benchmarks.cornell)", "round 4"),
}
CLUTTER = {
    "objects": Field("list[str]", "the objects of the round's initial scene"),
    "n_objects": Field("int>=0", "objects on the table at the start"),
    "attempts": Field("list[attempt]", "every search of the round, in order (see attempt)"),
    "executed": Field("int>=0", "attempts executed"),
    "successes": Field("int>=0", "successful attempts (= objects removed)"),
    "removed": Field("int>=0", "objects removed by grasping"),
    "fallen": Field("int>=0", "objects that left the table otherwise"),
    "ended": Field("ending", "cleared, truncated, nothing_found, agent_error or "
                   "agent_timeout"),
    "grasp_success_rate": Field("float?", "successes / executed"),
    "declutter_rate": Field("float?", "successes / n_objects"),
}
ATTEMPT = {
    "seconds": Field("float>=0", "search wall time, measured by the benchmark"),
    "agent_seconds": Field("float>=0?", "the agent's own SearchResult.seconds (null: the "
                           "agent failed)"),
    "evaluations": Field("int>=0", "candidates scored (0: the agent failed)"),
    "score": Field("float?", "the chosen rectangle's score"),
    "error": Field("str?", "what the agent did wrong (agent_error, agent_timeout), or null"),
    "executed": Field("bool", "false when the search found nothing or the agent failed"),
    "success": Field("bool", "the object was lifted"),
    "failure": Field("str?", "the env's failure reason, nothing_found, agent_error, "
                     "agent_timeout, or null"),
    "grasped_object": Field("str?", "the object the pads closed on"),
    "rectangle": Field("rectangle?", "the executed rectangle"),
    "cornell_correct": Field("bool?", "the rectangle metric's verdict (null: not executed)",
                             "round 4"),
}


def record_key(record: dict) -> tuple:
    """What a run is of: ``(scene, object or None, agent, seed)``."""
    return record["scene"], record.get("object"), record["agent"], record["seed"]


def digest(record: dict) -> str:
    """The 16-hex-character SHA-256 of ``record`` without its ``digest``, as canonical JSON."""
    body = {k: v for k, v in record.items() if k != "digest"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def sealed(record: dict) -> dict:
    """``record`` with its ``digest``."""
    return record | {"digest": digest(record)}


class ResultsWriter:
    """Writes a growing ``results.json`` the way ``json.dumps(payload, indent=1)`` would, byte
    for byte, encoding each run once: a command rewrites the file after every scene, and
    encoding every run again each time grows with the square of the runs (seconds for the
    default comparison's 720)."""

    def __init__(self):
        self._runs: list[str] = []
        self._encoded = 0

    def text(self, payload: dict) -> str:
        """``payload`` as JSON text; its ``runs`` may only have grown since the last call
        (the runs encoded before are not looked at again)."""
        runs = payload["runs"]
        if len(runs) < self._encoded:
            raise ValueError(f"results.json's runs shrank from {self._encoded} to {len(runs)}")
        # indent=1 puts a run two levels deep: its own lines shift by two spaces. JSON text
        # has no raw newline inside a string, so every newline is one of the layout's.
        self._runs += [json.dumps(r, indent=1).replace("\n", "\n  ")
                       for r in runs[self._encoded:]]
        self._encoded = len(runs)
        marker = "\0runs\0"
        head = json.dumps({**payload, "runs": marker}, indent=1)
        body = "[\n  " + ",\n  ".join(self._runs) + "\n ]" if self._runs else "[]"
        return head.replace(json.dumps(marker), body, 1)


# -- validation ---------------------------------------------------------------------------


def _type_error(value, kind: str) -> str | None:
    """Why ``value`` is not of ``kind`` (a :class:`Field` type), or None if it is."""
    if kind.endswith("?"):
        return None if value is None else _type_error(value, kind[:-1])
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if kind == "str":
        ok = isinstance(value, str)
    elif kind in ("int>=0", "seed"):
        ok = isinstance(value, int) and not isinstance(value, bool) and value >= 0 and (
            kind != "seed" or value <= MAX_SEED)
    elif kind in ("float", "float>=0"):
        ok = number and math.isfinite(value) and (kind == "float" or value >= 0)
    elif kind == "bool":
        ok = isinstance(value, bool)
    elif kind == "rectangle":
        ok = (isinstance(value, list) and len(value) == 5
              and not _type_error_all(value, "float"))
    elif kind == "scene":
        ok = value in SCENES
    elif kind == "ending":
        ok = value in ENDINGS
    elif kind == "object":
        ok = isinstance(value, dict)
    elif kind.startswith("list["):
        ok = isinstance(value, list) and (kind not in ("list[str]", "list[int]") or not
                                          _type_error_all(value, kind[5:-1].replace(
                                              "int", "int>=0")))
    else:
        raise ValueError(f"unknown field type {kind!r}")
    return None if ok else f"{json.dumps(value)[:60]} is not {_describe(kind)}"


def _type_error_all(values, kind: str) -> str | None:
    return next((e for e in (_type_error(v, kind) for v in values) if e), None)


def _describe(kind: str) -> str:
    return {"int>=0": "an integer >= 0", "seed": f"a seed (an integer 0 to {MAX_SEED})",
            "float": "a finite number", "float>=0": "a finite number >= 0", "bool": "true or "
            "false", "str": "a string", "rectangle": "5 finite numbers", "scene": "one of "
            f"{', '.join(SCENES)}", "ending": f"one of {', '.join(ENDINGS)}",
            "object": "an object"}.get(kind, kind)


def _check_fields(item, fields: dict, where: str) -> None:
    if not isinstance(item, dict):
        raise ValueError(f"{where} is not an object")
    missing = [k for k, f in fields.items() if k not in item and f.since is None]
    extra = [k for k in item if k not in fields]
    if missing or extra:
        raise ValueError(f"{where} " + "; ".join(
            ([f"lacks {', '.join(missing)}"] if missing else [])
            + ([f"has unknown {', '.join(extra)}"] if extra else [])))
    for name, field in fields.items():
        if name not in item:  # a field added later (Field.since)
            continue
        error = _type_error(item[name], field.type)
        if error:
            raise ValueError(f"{where}: {name}: {error}")


def _name(index: int, record) -> str:
    if not isinstance(record, dict):
        return f"run {index}"
    what = record.get("object") or record.get("scene")
    return f"run {index} ({record.get('agent')!s} on {what!s}, seed {record.get('seed')!s})"


def validate_record(record, index: int = 0) -> None:
    """Raise ValueError naming the record unless it follows the schema and its digest holds."""
    where = _name(index, record)
    if not isinstance(record, dict):
        raise ValueError(f"{where} is not an object")
    error = _type_error(record.get("scene"), "scene")
    if error:
        raise ValueError(f"{where}: scene: {error}")
    body = SINGLE if record["scene"] == "single" else CLUTTER
    _check_fields(record, RECORD | body, where)
    if body is CLUTTER:
        for i, attempt in enumerate(record["attempts"]):
            _check_fields(attempt, ATTEMPT, f"{where}, attempt {i}")
        executed = [a for a in record["attempts"] if a["executed"]]
        counts = {"executed": len(executed), "successes": sum(a["success"] for a in executed)}
        for key, value in counts.items():
            if record[key] != value:
                raise ValueError(f"{where}: {key} is {record[key]}, its attempts say {value}")
    if record["digest"] != digest(record):
        raise ValueError(f"{where} was edited after it was recorded (its digest does not "
                         "match its fields)")


def validate(payload, source: str = "results.json") -> dict:
    """``payload`` (a parsed results.json) if it follows the schema; else ValueError naming
    ``source`` and what is wrong (the record, for a record)."""
    try:
        if not isinstance(payload, dict):
            raise ValueError("not a JSON object")
        version = payload.get("schema_version")
        if version != SCHEMA_VERSION:
            raise ValueError(f"results schema {version or 1}, not {SCHEMA_VERSION} (written by "
                             "another version of the benchmarks)")
        _check_fields(payload, TOP_LEVEL, "the file")
        _check_fields(payload["config"], CONFIG, "config")
        for i, invocation in enumerate(payload["invocations"]):
            _check_fields(invocation, INVOCATION, f"invocation {i}")
        seen: dict = {}
        for i, record in enumerate(payload["runs"]):
            validate_record(record, i)
            if record["scene"] != payload["config"]["scene"]:
                raise ValueError(f"{_name(i, record)} is a {record['scene']} run in a "
                                 f"{payload['config']['scene']} file")
            key = record_key(record)
            if key in seen:
                raise ValueError(f"{_name(i, record)} repeats run {seen[key]}")
            seen[key] = i
    except ValueError as error:
        raise ValueError(f"{source}: {error}") from None
    return payload


def load(path: str | Path) -> dict:
    """The validated content of a results.json (ValueError naming the file and the fault)."""
    path = Path(path)
    try:
        payload = json.loads(path.read_text(), parse_constant=_no_constant)
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ValueError(f"{path} is not a results file ({error})") from None
    return validate(payload, str(path))



def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


# -- resuming ----------------------------------------------------------------------------

# Settings a resume must match exactly (objects, agents and seeds may differ: runs are added).
SAME_SETTINGS = ("protocol_version", "scene", "n_objects", "execute", "depth_noise",
                 "randomize", "robot", "hand", "evaluator")
SETTING_FLAGS = {"protocol_version": "protocol version", "scene": "--scene",
                 "n_objects": "--n-objects", "execute": "--execute (or --no-execute)",
                 "depth_noise": "--depth-noise", "randomize": "--randomize",
                 "robot": "--robot", "hand": "--robot (its hand)", "evaluator": "--evaluator"}
"""How messages name each of :data:`SAME_SETTINGS`: the command-line flag that sets it."""


def _flag_value(value) -> str:
    if isinstance(value, dict):  # the --evaluator record: its stages, not the file digests
        return repr({k: v for k, v in value.items() if k != "files"})
    return repr(value)


def check_resumable(previous: dict, config: dict, source: str) -> dict:
    """Raise ValueError unless ``previous`` (a validated file) may be resumed by ``config``
    (a new ``config`` section); return ``config`` with the input digests of both merged."""
    old = previous["config"]
    for key in SAME_SETTINGS:
        if old[key] != config[key]:
            raise ValueError(f"{source} was made with {SETTING_FLAGS[key]} "
                             f"{_flag_value(old[key])}, not {_flag_value(config[key])}; "
                             "use another --out")
    if old["fingerprint"]["code"] != config["fingerprint"]["code"]:
        raise ValueError(f"{source} was recorded by other code or assets (fingerprint "
                         f"{old['fingerprint']['code'][:12]}, now "
                         f"{config['fingerprint']['code'][:12]}); use another --out")
    changed = [f"{k} {old['versions'].get(k)} (now {v})" for k, v in config["versions"].items()
               if old["versions"].get(k) != v]
    if changed:
        raise ValueError(f"{source} was recorded under other versions: {', '.join(changed)}; "
                         "use another --out (or the versions of constraints.txt)")
    merged = {}
    for part, what in (("objects", "the object"), ("agents", "the agent"),
                       ("collision", "the object (collision pieces)")):
        before, now = old["fingerprint"].get(part, {}), config["fingerprint"].get(part, {})
        for name in before.keys() & now.keys():
            if before[name] != now[name]:
                changed = _changed_inputs(before[name], now[name])
                raise ValueError(f"{source} has runs of {what} {name!r} made from other files "
                                 f"({changed or 'its contents changed since'}); use another "
                                 "--out")
        merged[part] = before | now
    merged["unfollowed"] = (old["fingerprint"].get("unfollowed", {})
                            | config["fingerprint"].get("unfollowed", {}))
    return config | {"fingerprint": config["fingerprint"] | merged}


def _changed_inputs(before, now) -> str:
    """Which of an agent's inputs (``{file: digest}``) differ, in words; '' for a digest."""
    if not (isinstance(before, dict) and isinstance(now, dict)):
        return ""
    words = [f"{k} changed" for k in sorted(before.keys() & now.keys()) if before[k] != now[k]]
    words += [f"{k} is new" for k in sorted(now.keys() - before.keys())]
    words += [f"{k} is gone" for k in sorted(before.keys() - now.keys())]
    return ", ".join(words)


def invocation(module: str, argv: list[str] | None = None) -> dict:
    """This command's :data:`INVOCATION` entry: the process's own command line, or, for a
    call from Python with ``argv``, ``python -m module argv...``."""
    from grasp_env._cpu import cpu_record
    from grasp_env.util.threads import thread_settings

    commit, dirty = _git_state()
    if argv is None:
        command = ["python", *sys.orig_argv[1:]]
    else:
        command = ["python", "-m", module, *argv]
    return {"command": shlex.join(command), "cwd": os.getcwd(), "git_commit": commit,
            "git_dirty": dirty, "started": datetime.now(UTC).isoformat(timespec="seconds"),
            "machine": f"{platform.machine()}, {os.cpu_count()} cpus, {platform.platform()}",
            "threads": thread_settings(), "cpu": cpu_record()}


def _git_state() -> tuple[str | None, bool | None]:
    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                                text=True, timeout=10)
        if commit.returncode != 0:
            return None, None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None, None
    return commit.stdout.strip(), bool(dirty.stdout.strip())


# -- the schema's page ---------------------------------------------------------------------


def schema_markdown() -> str:
    """The schema as a markdown page (docs/results_schema.md)."""

    def section(title: str, fields: dict, intro: str) -> list[str]:
        rows = [f"| `{name}` | `{f.type}` | {f.doc}"
                f"{f' (since {f.since}; older files may lack it)' if f.since else ''} |"
                for name, f in fields.items()]
        return [f"## {title}", "", intro, "", "| field | type | meaning |", "|---|---|---|",
                *rows, ""]

    lines = [
        "# The results.json schema",
        "",
        f"Schema version {SCHEMA_VERSION}, written by `benchmarks/compare_search.py` (and the "
        "leaderboard, which runs it) for single-object and clutter runs alike; generated from "
        "`benchmarks/results.py` by `python -m benchmarks.results --doc "
        "docs/results_schema.md`. Types: `?` allows null; `rectangle` is 5 finite numbers; "
        f"`seed` an integer 0 to {MAX_SEED}. A file is checked whole when a run resumes or "
        "a report reads it (`python -m benchmarks.results FILE` checks one by hand): a field "
        "missing, unknown or of another type, a run recorded twice or a record whose digest "
        "does not match its fields is refused, naming the record.",
        "",
    ]
    lines += section("Top level", TOP_LEVEL, "")
    lines += section("config", CONFIG, "A resume refuses a file whose settings ("
                     + ", ".join(f"`{k}`" for k in SAME_SETTINGS) + "), code digest or "
                     "versions differ, or whose object and plug-in digests differ for an "
                     "object or agent both have.")
    lines += section("invocation", INVOCATION, "")
    lines += section("Every run record", RECORD, "Runs are keyed by (scene, object, agent, "
                     "seed); a file holds one scene kind.")
    lines += section("A single-object run (scene single)", SINGLE, "Besides the fields "
                     "above.")
    lines += section("A clutter round (scene pile or packed)", CLUTTER, "Besides the fields "
                     "above; the seed fixes the round's initial scene.")
    lines += section("attempt", ATTEMPT, "One search of a clutter round and its grasp.")
    lines += ["## Migrating from schema 2", "",
              "Schema 3 (round 4) adds `agent_seconds` and `error` to every single-object "
              "record and clutter attempt, the endings `agent_error` and `agent_timeout`, and "
              "records an agent's inputs per file (`config.fingerprint.agents`: {spec: {input: "
              "SHA-256}}, with `unfollowed`), and the robot and its hand in the config "
              "(`config.robot`, `config.hand`: a schema-2 file's runs were all the gantry's). "
              "Its `seconds` is the benchmark's own clock around "
              "`search()`, where schema 2 recorded the agent's report: the two are not "
              "comparable, so a schema-2 file is not upgraded in place (a resume refuses it, "
              "naming both versions). Rerun into a new `--out`; every other field of a schema-2 "
              "run (rectangle, score, evaluations, outcome) is what schema 3 records for the "
              "same code and seeds.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    if args[:1] == ["--doc"] and len(args) == 2:
        Path(args[1]).write_text(schema_markdown())
        print(f"wrote {args[1]}")
        return 0
    if not args or args[0].startswith("-"):
        print("usage: python -m benchmarks.results FILE [FILE ...] | --doc PAGE.md",
              file=sys.stderr)
        return 2
    status = 0
    for name in args:
        try:
            payload = load(name)
            print(f"{name}: valid, {len(payload['runs'])} runs (schema {SCHEMA_VERSION})")
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            status = 1
    return status


if __name__ == "__main__":
    raise SystemExit(main())
