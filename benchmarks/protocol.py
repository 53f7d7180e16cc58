"""Protocol v1: the named suites a result can cite, each a fixed list of parts (scene kind,
objects, look, seeds), and the version every results.json records.

=========  ============================================================  ==========  ======
suite      objects                                                       look        seeds
=========  ============================================================  ==========  ======
paper      the paper's six, one object a scene                           plain       0-29
unseen     the 9 test-split YCB scans and gen:0..6, one object a scene   plain and   0-9
                                                                         randomized
pile       rounds of 5 objects drawn from the test split, dropped        plain       0-29
packed     rounds of 5 objects drawn from the test split, placed         plain       0-29
=========  ============================================================  ==========  ======

Changing a suite (its objects, seeds, looks, round size, the run rules) means a new
:data:`PROTOCOL_VERSION`; results of another version are never resumed or mixed.
``--quick`` runs a smoke-size slice of every part (its first objects and seeds), reported as
such and never mixed with a full run (it writes elsewhere).
"""

from __future__ import annotations

from dataclasses import dataclass

from grasp_env.objects.splits import PAPER_OBJECTS, TEST_OBJECTS

PROTOCOL_VERSION = "1"
UNSEEN_SCANS = tuple(o for o in TEST_OBJECTS if o not in PAPER_OBJECTS)
GENERATED = "gen:0..6"


@dataclass(frozen=True)
class Part:
    """One comparison run of a suite: compare_search's settings for it."""

    name: str
    scene: str
    objects: tuple[str, ...]
    seeds: int
    randomize: str = "none"
    n_objects: int = 5

    def options(self, quick: bool = False) -> dict:
        """compare_search ``Config`` fields of this part (``quick``: a smoke-size slice)."""
        objects, seeds, n_objects = self.objects, self.seeds, self.n_objects
        if quick:
            objects = objects if self.scene != "single" else objects[:2]
            seeds, n_objects = 1, min(n_objects, 3)
        return {"scene": self.scene, "objects": objects, "seeds": str(seeds),
                "randomize": self.randomize,
                "n_objects": n_objects if self.scene != "single" else None}


SUITES: dict[str, tuple[Part, ...]] = {
    "paper": (Part("plain", "single", PAPER_OBJECTS, 30),),
    "unseen": (Part("plain", "single", (*UNSEEN_SCANS, GENERATED), 10),
               Part("randomized", "single", (*UNSEEN_SCANS, GENERATED), 10, "full")),
    "pile": (Part("plain", "pile", ("test",), 30),),
    "packed": (Part("plain", "packed", ("test",), 30),),
}
"""Suite name -> its parts, in the order the leaderboard runs them."""


def suite_names(names) -> list[str]:
    """``names`` checked against :data:`SUITES` (ValueError naming an unknown one)."""
    unknown = [n for n in names if n not in SUITES]
    if unknown:
        raise ValueError(f"unknown suite {unknown[0]!r}; suites: {', '.join(SUITES)}")
    return list(dict.fromkeys(names))
