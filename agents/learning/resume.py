"""Whether a dataset run may resume (or extend) the dataset in its ``--out``: the options
it was made with (``meta.json``) against this run's, each difference named by its flag."""

from __future__ import annotations

from pathlib import Path

from agents.learning import shards


def check_resumable(config, labels_version: int) -> int | None:
    """Refuse a rerun of :class:`~agents.learning.dataset.DatasetConfig` ``config`` into a
    dataset of other options or of another ``labels_version``, naming each option that
    differs by its flag; return the dataset's scene count when this run extends it (more
    ``--scenes``, all else the same: scene ``i`` depends on ``--seed + i`` and the options
    alone), else None."""
    out, wanted = config.out, config.record()
    if not (out / shards.META_FILENAME).exists():
        return None
    meta = shards.read_meta(out)
    recorded = meta.get("config")
    version = meta.get("label_version", (recorded or {}).get("labels_version"))
    if version != labels_version:
        raise ValueError(
            f"{out} holds a dataset of label version {version}; this code labels version "
            f"{labels_version} (other candidates, outcomes or fields): use another --out"
        )
    if not isinstance(recorded, dict):
        raise ValueError(f"{out}/{shards.META_FILENAME} records no options; use another --out")
    if "sleep_tolerance" not in recorded:
        # Made before the option: every body simulated, which --sleep-tolerance 0 repeats
        # bit for bit (labels, failures and lift heights of a 1,152-trial mix sample).
        recorded = recorded | {"sleep_tolerance": 0.0}
    if "robot" not in recorded:
        # Made before the option: the gantry's lifts labelled it.
        from grasp_env.robots import make_robot

        recorded = recorded | {"robot": "gantry", "hand": make_robot("gantry").hand.as_dict()}
    differ = [key for key in sorted(set(recorded) | set(wanted))
              if recorded.get(key) != wanted.get(key) and key != "split"]
    if differ == ["scenes"] and isinstance(recorded["scenes"], int) \
            and recorded["scenes"] < config.scenes:
        return recorded["scenes"]
    if differ:
        raise ValueError(f"{out} holds a dataset made with other options: "
                         f"{'; '.join(_difference(key, recorded, wanted) for key in differ)}; "
                         "use the dataset's options to resume (or more --scenes to extend it), "
                         "or another --out")
    return None


def _difference(key: str, recorded: dict, wanted: dict) -> str:
    """One differing option of a resume, by its flag: the dataset's value, then this run's."""
    def shown(value):
        text = " ".join(value) if isinstance(value, list | tuple) else repr(value)
        return text if len(text) <= 60 else text[:57] + "..."

    if key == "objects":  # the resolved names; say what was asked for too
        return (f"--objects {shown(recorded.get('split'))} ({len(recorded.get(key) or [])} "
                f"objects), now {shown(wanted.get('split'))} ({len(wanted[key])} objects)")
    if key == "object_files":
        changed = sorted(name for name in set(recorded.get(key) or {}) | set(wanted[key])
                         if (recorded.get(key) or {}).get(name) != wanted[key].get(name))
        return f"--objects mesh files changed since: {shown([Path(n).name for n in changed])}"
    if key == "scenes" and isinstance(recorded.get(key), int) and recorded[key] > wanted[key]:
        return (f"--scenes {recorded[key]} in the dataset, now {wanted[key]} (a dataset is "
                "extended, never shrunk)")
    flag = "--" + key.replace("_", "-")
    return f"{flag} {shown(recorded.get(key))} in the dataset, now {shown(wanted.get(key))}"
