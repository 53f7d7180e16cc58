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


def log_ticks(axis) -> None:
    """Plain major labels on a log axis (1, 0.1, 0.02...), no minor labels: matplotlib's own
    minor labels of a short log range overlap each other."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axis.set_minor_formatter(NullFormatter())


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
        log_ticks(ax.yaxis)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def speed_success_figure(path: Path, panels: dict[str, list[dict]], title: str) -> None:
    """One panel per suite, one point per agent: median search seconds (log x, its IQR as a
    horizontal bar) against success (y, its Wilson interval as a vertical bar).

    ``panels``: ``{panel title: points}``, a point a dict with ``agent``, ``seconds``
    (median, q1, q3) and ``success`` (rate, low, high) and ``label`` (the y axis).
    """
    plt = _pyplot()
    agents = list(dict.fromkeys(p["agent"] for points in panels.values() for p in points))
    columns = min(2, len(panels))
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns + 1.8, 3.3 * rows),
                             squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax, (name, points) in zip(axes.flat, panels.items(), strict=False):
        for p in points:
            (t, t1, t3), (s, lo, hi) = p["seconds"], p["success"]
            rgb = np.array(colour(p["agent"], agents)) / 255
            # max(0, ...): a Wilson bound at 100% can round a hair below the rate itself
            ax.errorbar([t], [s], xerr=[[max(0.0, t - t1)], [max(0.0, t3 - t)]],
                        yerr=[[max(0.0, s - lo)], [max(0.0, hi - s)]],
                        fmt="o", color=rgb, markeredgecolor="black", ecolor=rgb, capsize=3,
                        label=p["agent"])
        ax.set_xscale("log")
        log_ticks(ax.xaxis)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("search s (median, IQR)", fontsize=8)
        ax.set_ylabel(points[0]["label"] if points else "", fontsize=8)
        low = min((p["success"][1] for p in points), default=0.0)
        ax.set_ylim(max(0.0, low - 0.05), 1.02)
        ax.grid(True, which="both", alpha=0.3)
        ax.tick_params(labelsize=7)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="center right", borderaxespad=0.5)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0, 1 - 1.6 / fig.get_figwidth(), 1))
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
