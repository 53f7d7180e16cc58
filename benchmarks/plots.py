"""Figures the reports share: agent colours, rectangles drawn on a frame, grouped bars and
the speed-versus-success scatter. Matplotlib is imported inside the functions (Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

# The paper's colours (Figs. 6 and 8), RGB; other agents cycle through the rest.
PAPER_COLOURS = {
    "global": (255, 215, 0),
    "cascade": (0, 200, 0),
    "pyramid-3": (230, 0, 0),
    "pyramid-2": (0, 90, 255),
}
OTHER_COLOURS = [(255, 0, 255), (0, 220, 220), (255, 140, 0), (160, 160, 160)]


def paper_key(agent: str) -> str | None:
    """Which of the paper's methods an agent spec stands for, if any."""
    normal = agent.replace(":layers=", "-")
    return normal if normal in PAPER_COLOURS else None


def colour(agent: str, agents: list[str]) -> tuple[int, int, int]:
    """The agent's RGB colour: the paper's for its methods, else one of the others in turn."""
    key = paper_key(agent)
    if key:
        return PAPER_COLOURS[key]
    others = [a for a in agents if not paper_key(a)]
    return OTHER_COLOURS[others.index(agent) % len(OTHER_COLOURS)]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def bar_figure(path: Path, values: dict, groups: list[str], agents: list[str], ylabel: str,
               log: bool = False) -> None:
    """Grouped bars, one group per ``groups`` item, one bar per agent (``values[agent][group]``,
    None drawn as no bar); the legend sits beside the axes, never over a bar."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(max(6, 1.4 * len(groups)) + 1.8, 3.6))
    width = 0.8 / len(agents)
    x = np.arange(len(groups))
    for i, a in enumerate(agents):
        vals = [values.get(a, {}).get(g) for g in groups]
        ax.bar(x + (i - (len(agents) - 1) / 2) * width,
               [np.nan if v is None else v for v in vals], width, label=a,
               color=np.array(colour(a, agents)) / 255, edgecolor="black", linewidth=0.4)
    ax.set_xticks(x, [Path(g).name for g in groups], rotation=20)
    ax.set_ylabel(ylabel)
    if log:
        ax.set_yscale("log")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def speed_success_figure(path: Path, points: list[dict], title: str) -> None:
    """One point per agent: median search seconds (log x) against lift success (y), with the
    success interval as a vertical bar and the time's IQR as a horizontal one.

    ``points``: dicts with ``agent``, ``seconds`` (median, q1, q3) and ``success``
    (rate, low, high).
    """
    plt = _pyplot()
    agents = [p["agent"] for p in points]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for p in points:
        (t, t1, t3), (s, lo, hi) = p["seconds"], p["success"]
        rgb = np.array(colour(p["agent"], agents)) / 255
        ax.errorbar([t], [s], xerr=[[t - t1], [t3 - t]], yerr=[[s - lo], [hi - s]], fmt="o",
                    color=rgb, markeredgecolor="black", ecolor=rgb, capsize=3, label=p["agent"])
    ax.set_xscale("log")
    ax.set_xlabel("search time per grasp (s, median and IQR, log scale)")
    ax.set_ylabel("lift success (Wilson 95%)")
    ax.set_ylim(max(0.0, min(p["success"][1] for p in points) - 0.05), 1.0)
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_rectangles(path: Path, image: dict, agents: list[str]) -> None:
    """Write ``image["rgb"]`` with each agent's rectangle (``image["rectangles"]``) drawn in
    its colour (the jaw edges thicker), and a legend."""
    import cv2

    from grasp_env.geometry.rectangles import rectangle_corners

    bgr = cv2.cvtColor(image["rgb"], cv2.COLOR_RGB2BGR)
    for a in agents:
        rect = image["rectangles"].get(a)
        if rect is None or not np.isfinite(rect).all():  # nothing found: nothing to draw
            continue
        pts = np.round(rectangle_corners(rect)).astype(np.int32)
        r, g, b = colour(a, agents)
        cv2.polylines(bgr, [pts], True, (b, g, r), 2, cv2.LINE_AA)
        # The jaw edges (across the closing axis) thicker, as in the Cornell drawings.
        cv2.line(bgr, tuple(pts[1]), tuple(pts[2]), (b, g, r), 3, cv2.LINE_AA)
        cv2.line(bgr, tuple(pts[3]), tuple(pts[0]), (b, g, r), 3, cv2.LINE_AA)
    y = 22
    for a in agents:
        r, g, b = colour(a, agents)
        cv2.putText(bgr, a, (10, y), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (b, g, r), 2, cv2.LINE_AA)
        y += 22
    cv2.imwrite(str(path), bgr)
