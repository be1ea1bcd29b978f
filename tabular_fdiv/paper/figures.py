"""One function per figure of the paper: computed data in, a matplotlib Figure out.

Every function takes the data (never recomputes it) and an optional ``ax``
(or ``axes``), and returns the Figure.  Figures are built with
:class:`matplotlib.figure.Figure` directly, so no pyplot state and no GUI
backend are involved.  One colour per divergence across every figure, from the
Okabe-Ito colour-blind-safe palette.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import math
from typing import Any, cast

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..margins import greater
from .studies import CRASH_LEVEL, FIT

__all__ = ["COLOURS", "steering_figure", "cartoon_figure", "bandit_expert_figure", "gridworld_figure",
           "grid_policy_figure", "rollouts_figure", "table1_figure", "control_noise_figure", "h2_figure",
           "dagger_figure", "mujoco_figure", "landscape_figure", "h3_basins_figure", "OUTCOME_COLOURS",
           "switch_points_figure", "readings_grid_figure", "save_figure", "figure_bytes", "quantise", "SIGNIFICANT"]

#: Okabe-Ito colours, one per divergence (and for the expert).
COLOURS = {"expert": "#000000", "rkl": "#0072B2", "js": "#E69F00", "kl": "#009E73", "tv": "#CC79A7",
           "hellinger": "#56B4E9", "pearson": "#D55E00", "neyman": "#F0E442", "jeffreys": "#999999",
           "gan": "#882255", "js_weighted": "#44AA99", "alpha": "#332288", "preferred": "#D55E00"}
LABELS = {"rkl": "RKL", "js": "JS", "kl": "KL", "tv": "TV", "expert": "expert"}
#: Okabe-Ito colours of the H3 outcomes (none of them a divergence's colour in the same figure).
OUTCOME_COLOURS = {"collapsed": "#56B4E9", "interpolating": "#D55E00", "balanced": "#CC79A7"}
ARROW = {"up": (0, 0.32), "right": (0.32, 0), "down": (0, -0.32), "left": (-0.32, 0)}
GRID_ACTIONS = ("up", "right", "down", "left")


# ------------------------------------------------------------ saving, byte for byte
#: Each drawn coordinate array is rounded to this many digits of its largest magnitude before a figure is
#: saved: two machines whose BLAS or libm differ in the last bits of a result (1e-8 was seen in the H2
#: figure's points) then write the same PDF.  1e-6 of an axis' range is far below a printed point.
SIGNIFICANT = 6
#: What the files say made them, instead of matplotlib's version string (which would change their bytes with
#: every matplotlib release) and, for PDF and SVG, instead of the time of the run.
_CREATOR = "tabular-fdiv"
_METADATA = {"pdf": {"Creator": _CREATOR, "Producer": _CREATOR, "CreationDate": None, "ModDate": None},
             "svg": {"Creator": _CREATOR, "Date": None},
             "png": {"Software": _CREATOR}}
#: Settings that make a save deterministic: SVG element ids from a fixed salt, a fixed PDF compression level.
_RC = {"svg.hashsalt": _CREATOR, "pdf.compression": 6, "svg.fonttype": "path"}


def _round(x: Any) -> Any:
    """``x`` rounded to :data:`SIGNIFICANT` digits of its largest finite magnitude (non-numeric data unchanged)."""
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError):
        return x
    finite = np.isfinite(a)
    if a.size == 0 or not finite.any():
        return a
    top = float(np.max(np.abs(a[finite])))
    if top == 0.0:
        return a + 0.0
    step = 10.0 ** (math.floor(math.log10(top)) - SIGNIFICANT)
    out = a.copy()
    out[finite] = np.round(a[finite] / step) * step + 0.0  # + 0.0: no "-0" in the file
    return out


def _round_columns(xy: Any) -> Any:
    a = np.asarray(xy)
    if a.ndim != 2 or a.shape[0] == 0 or not np.issubdtype(a.dtype, np.number):
        return xy
    return np.column_stack([_round(a[:, j]) for j in range(a.shape[1])])


def quantise(fig: Figure) -> Figure:
    """Round the data of every line, scatter, filled area, bar and image of ``fig`` (see :data:`SIGNIFICANT`).

    Called by :func:`save_figure` before anything is drawn, so limits and ticks follow the rounded data.
    """
    from matplotlib.collections import LineCollection, PathCollection, PolyCollection
    from matplotlib.image import AxesImage
    from matplotlib.patches import Rectangle

    for ax in fig.axes:
        for line in ax.get_lines():
            line.set_data(_round(line.get_xdata(orig=True)), _round(line.get_ydata(orig=True)))
        for coll in ax.collections:
            offsets = np.asarray(coll.get_offsets())
            if len(offsets):
                coll.set_offsets(_round_columns(np.asarray(offsets)))
            if isinstance(coll, LineCollection):
                coll.set_segments([_round_columns(seg) for seg in coll.get_segments()])
            elif isinstance(coll, PolyCollection) and not isinstance(coll, PathCollection):
                paths = coll.get_paths()  # (PolyCollection.set_paths takes vertex arrays, not Paths: keep the codes)
                codes: Any = [p.codes for p in paths]
                coll.set_verts_and_codes([_round_columns(p.vertices) for p in paths], codes)
        for patch in ax.patches:
            if isinstance(patch, Rectangle):
                x, y, w, h = (float(_round(v)) for v in (patch.get_x(), patch.get_y(), patch.get_width(),
                                                          patch.get_height()))
                patch.set_bounds(x, y, w, h)
        for im in ax.get_images():
            if isinstance(im, AxesImage):
                arr = im.get_array()
                if arr is not None and np.issubdtype(np.asarray(arr).dtype, np.floating):
                    im.set_data(_round(np.ma.filled(arr, np.nan)) if np.ma.isMaskedArray(arr) else _round(arr))
    return fig


def save_figure(fig: Figure, target: Any, fmt: str, *, dpi: int = 150) -> None:
    """Save ``fig`` as ``fmt`` (``png``, ``pdf`` or ``svg``) to a path or binary file, the same bytes on every
    machine and every run for the same data: coordinates rounded (:func:`quantise`), no dates, a fixed
    creator instead of matplotlib's version, SVG ids from a fixed salt."""
    import matplotlib

    if fmt not in _METADATA:
        raise ValueError(f"format must be one of {', '.join(_METADATA)}, got {fmt!r}")
    quantise(fig)
    with matplotlib.rc_context(cast(Any, _RC)):
        fig.savefig(target, format=fmt, dpi=dpi if fmt == "png" else None, metadata=_METADATA[fmt])


def figure_bytes(fig: Figure, fmt: str = "png", *, dpi: int = 150) -> bytes:
    """The bytes :func:`save_figure` writes (what the HTML report embeds)."""
    import io

    buf = io.BytesIO()
    save_figure(fig, buf, fmt, dpi=dpi)
    return buf.getvalue()


def _owner(ax: Axes) -> Figure:
    """The figure an ``ax`` given by the caller lives in."""
    return cast(Figure, ax.figure)


def _fig_ax(ax: Axes | None, size: tuple[float, float] = (4.0, 3.0)) -> tuple[Figure, Axes]:
    if ax is not None:
        return _owner(ax), ax
    fig = Figure(figsize=size, dpi=150, layout="constrained")
    return fig, fig.add_subplot()


def _panel_row(axes: Sequence[Axes] | None, n: int, size: tuple[float, float], **subplots: Any) -> tuple[Figure, Any]:
    """``(figure, panels)``: ``n`` panels side by side in a new figure of ``size`` per panel, or the caller's
    ``axes`` in their own figure."""
    if axes is None:
        fig = Figure(figsize=(size[0] * n, size[1]), dpi=150, layout="constrained")
        axes = fig.subplots(1, n, **subplots)
    else:
        fig = _owner(axes[0])
    return fig, np.atleast_1d(cast(Any, axes))


def _style(ax: Axes) -> None:
    ax.tick_params(labelsize=8)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)


def _finish(ax: Axes, title: str, *, xlabel: str | None = None, ylabel: str | None = None, title_size: int = 10,
            legend: bool = True) -> None:
    """A panel's axis labels (size 9) and title, its frameless legend (size 7) and the house style."""
    if xlabel is not None:
        ax.set_xlabel(xlabel, fontsize=9)
    if ylabel is not None:
        ax.set_ylabel(ylabel, fontsize=9)
    ax.set_title(title, fontsize=title_size)
    if legend:
        ax.legend(fontsize=7, frameon=False)
    _style(ax)


# ------------------------------------------------------- steering / cartoon
def steering_figure(fit: Any, ax: Axes | None = None) -> Figure:
    """Fig. 1: a two-mode expert steering around an obstacle and the Gaussian learner each divergence fits."""
    fig, ax = _fig_ax(ax, (5.0, 3.0))
    deg = np.degrees(fit.angle)
    ax.axvspan(-math.degrees(fit.obstacle), math.degrees(fit.obstacle), color="#dddddd", label="obstacle")
    ax.plot(deg, fit.expert, color=COLOURS["expert"], lw=2, label="expert (left or right)")
    for key, q in fit.learners.items():
        ax.plot(deg, q, color=COLOURS.get(key, "grey"), lw=1.5, ls="--",
                label=f"{LABELS.get(key, key)} fit: P(crash) = {fit.crash[key]:.2f}")
    _finish(ax, "unimodal learner fitted to a bimodal expert", xlabel="steering angle (degrees)",
            ylabel="probability per grid cell")
    return fig


def cartoon_figure(fit: Any, axes: Sequence[Axes] | None = None) -> Figure:
    """Fig. 2 (mode collapsing vs covering): expert and each fitted learner, one panel each."""
    keys = list(fit.learners)
    fig, panels = _panel_row(axes, len(keys), (3.0, 2.6), sharey=True)
    deg = np.degrees(fit.angle)
    for ax, key in zip(panels, keys):
        ax.axvspan(-math.degrees(fit.obstacle), math.degrees(fit.obstacle), color="#dddddd")
        ax.fill_between(deg, fit.expert, color=COLOURS["expert"], alpha=0.25, label="expert")
        ax.plot(deg, fit.learners[key], color=COLOURS.get(key, "grey"), lw=2, label=LABELS.get(key, key))
        kind = {True: "mode covering", False: "mode collapsing", None: "at the covering threshold"}[
            greater(fit.crash[key], CRASH_LEVEL, FIT)]  # the js-covers-modes claim's rule and margin
        _finish(ax, f"{LABELS.get(key, key)}: {kind}", xlabel="steering angle (degrees)")
    panels[0].set_ylabel("probability per grid cell", fontsize=9)
    return fig


# ------------------------------------------------------------ environments
def bandit_expert_figure(chosen: np.ndarray, executed: np.ndarray, ax: Axes | None = None) -> Figure:
    """Fig. 3a: the bandit expert's action distribution (chosen, and executed under control noise)."""
    fig, ax = _fig_ax(ax, (3.2, 2.6))
    x = np.arange(3)
    ax.bar(x - 0.2, chosen, 0.4, color="#bbbbbb", label="chosen")
    ax.bar(x + 0.2, executed, 0.4, color=COLOURS["expert"], label="executed (with noise)")
    ax.set_xticks(x, ["a", "b", "c"])
    _finish(ax, "bandit expert", xlabel="action", ylabel="probability")
    return fig


def _grid_axes(ax: Axes, rows: int, cols: int) -> None:
    ax.set_xlim(-0.5, cols - 0.5)
    ax.set_ylim(rows - 0.5, -0.5)
    ax.set_xticks(range(cols))
    ax.set_yticks(range(rows))
    ax.set_xticks(np.arange(-0.5, cols), minor=True)
    ax.set_yticks(np.arange(-0.5, rows), minor=True)
    ax.grid(which="minor", color="#888888", lw=0.8)
    ax.tick_params(which="both", length=0, labelsize=7)
    ax.set_aspect("equal")


def gridworld_figure(settings: Mapping[str, Any], ax: Axes | None = None) -> Figure:
    """Fig. 3b: the gridworld: start S, terminal T, the undesirable centre, obstacles."""
    fig, ax = _fig_ax(ax, (2.6, 2.6))
    rows, cols = settings["rows"], settings["cols"]
    _grid_axes(ax, rows, cols)
    c_r, c_c = settings["centre"]
    ax.add_patch(_rect(c_r, c_c, "#D55E00", 0.35))
    for r, c in settings.get("obstacles", []):
        ax.add_patch(_rect(r, c, "#444444", 0.8))
    for (r, c), text in ((settings["start"], "S"), (settings["terminal"], "T")):
        ax.text(c, r, text, ha="center", va="center", fontsize=14, weight="bold")
    ax.text(c_c, c_r + 0.32, "undesirable", ha="center", va="center", fontsize=6)
    ax.set_title("gridworld", fontsize=10)
    return fig


def _rect(r: int, c: int, colour: str, alpha: float) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((c - 0.5, r - 0.5), 1, 1, color=colour, alpha=alpha, lw=0)


def grid_policy_figure(policy: np.ndarray, settings: Mapping[str, Any], ax: Axes | None = None, *,
                       title: str = "", colour: str = "#000000") -> Figure:
    """A gridworld policy as arrows whose length is the probability of each move (Fig. 3c, Table 1)."""
    fig, ax = _fig_ax(ax, (2.6, 2.6))
    rows, cols = settings["rows"], settings["cols"]
    _grid_axes(ax, rows, cols)
    t = tuple(settings["terminal"])
    obstacles = {tuple(o) for o in settings.get("obstacles", [])}
    for s in range(rows * cols):
        r, c = divmod(s, cols)
        if (r, c) == t or (r, c) in obstacles:
            ax.text(c, r, "T" if (r, c) == t else "#", ha="center", va="center", fontsize=12, weight="bold")
            continue
        for a, name in enumerate(GRID_ACTIONS):
            dx, dy = ARROW[name]
            p = float(policy[s, a])
            if p > 0.06:  # control noise alone puts eps/4 on every move: leave those out
                ax.arrow(c, r, dx * p * 1.4, -dy * p * 1.4, width=0.02 + 0.05 * p, head_width=0.1 + 0.12 * p,
                         length_includes_head=True, color=colour, alpha=0.35 + 0.65 * p, lw=0)
    s_r, s_c = settings["start"]
    ax.text(s_c - 0.35, s_r + 0.38, "S", fontsize=8, weight="bold")
    ax.set_title(title, fontsize=9)
    return fig


def rollouts_figure(paths: Sequence[np.ndarray], settings: Mapping[str, Any], ax: Axes | None = None) -> Figure:
    """Fig. 3d: expert rollouts, cell paths with a small seeded jitter so that overlapping paths show."""
    fig, ax = _fig_ax(ax, (2.6, 2.6))
    rows, cols = settings["rows"], settings["cols"]
    _grid_axes(ax, rows, cols)
    rng = np.random.default_rng(0)
    for states in paths:
        r, c = np.divmod(np.asarray(states), cols)
        j = rng.normal(scale=0.06, size=2)
        ax.plot(c + j[0], r + j[1], color="#0072B2", alpha=0.35, lw=1)
    for (r, c), text in ((settings["start"], "S"), (settings["terminal"], "T")):
        ax.text(c, r, text, ha="center", va="center", fontsize=12, weight="bold")
    ax.set_title(f"{len(paths)} expert rollouts", fontsize=10)
    return fig


def _bars(ax: Axes, probs: np.ndarray, colour: str, title: str) -> None:
    ax.bar(np.arange(3), probs, color=colour)
    ax.set_xticks(range(3), ["a", "b", "c"])
    ax.set_ylim(0, 1)
    ax.set_title(title, fontsize=9)
    _style(ax)


def table1_figure(h1: Mapping[str, Mapping[str, Any]], h3: Mapping[str, Mapping[str, Any]],
                  settings: Mapping[str, Any]) -> Figure:
    """Table 1: global optima by enumeration (H1) and policy-gradient local optima (H3), bandit and gridworld.

    Args:
        h1, h3: ``{"bandit": {key: pi[1, 3]}, "gridworld": {key: pi[S, 4]}}``.
        settings: the gridworld's settings.
    """
    keys = list(h1["bandit"])
    fig = Figure(figsize=(2.0 * 2 * len(keys), 4.6), dpi=150, layout="constrained")
    axes = fig.subplots(2, 2 * len(keys))
    for row, (name, data) in enumerate((("H1 global", h1), ("H3 local (policy gradient)", h3))):
        for j, key in enumerate(keys):
            _bars(axes[row, j], np.asarray(data["bandit"][key])[0], COLOURS.get(key, "grey"),
                  f"{name}\nbandit, {LABELS.get(key, key)}")
            grid_policy_figure(np.asarray(data["gridworld"][key]), settings, axes[row, len(keys) + j],
                               title=f"{name}\ngridworld, {LABELS.get(key, key)}", colour=COLOURS.get(key, "grey"))
        axes[row, 0].set_ylabel("probability", fontsize=8)
    return fig


def control_noise_figure(eps: np.ndarray, values: Mapping[str, Mapping[str, np.ndarray]],
                         optimal: Mapping[str, Sequence[str]], axes: Sequence[Axes] | None = None) -> Figure:
    """Fig. 4: each policy's divergence against eps0, one panel per divergence, the optimum marked."""
    keys = list(values)
    fig, panels = _panel_row(axes, len(keys), (3.2, 2.8))
    styles = {"A": "-", "B": ":", "M": "--"}
    for ax, key in zip(panels, keys):
        for pol, v in values[key].items():
            ax.plot(eps, v, ls=styles.get(pol, "-"), color=COLOURS.get(key, "grey"), lw=1.5, label=pol)
        best = np.array([values[key][p][i] for i, p in enumerate(optimal[key])])
        ax.scatter(eps, best, s=6, color="#000000", zorder=3, label="optimum")
        switches = [i for i in range(1, len(eps)) if optimal[key][i] != optimal[key][i - 1]]
        for i in switches:
            ax.axvline(eps[i], color="#888888", lw=0.6)
        _finish(ax, LABELS.get(key, key), xlabel="control noise eps0", ylabel=f"{LABELS.get(key, key)} (nats)")
    return fig


def h2_figure(true: Mapping[str, np.ndarray], estimate: Mapping[str, np.ndarray],
              preferred: Mapping[str, np.ndarray], axes: Sequence[Axes] | None = None) -> Figure:
    """Fig. 5: normalised estimate against normalised truth per policy; preferred policies highlighted."""
    keys = list(true)
    fig, panels = _panel_row(axes, len(keys), (3.0, 3.0))
    for ax, key in zip(panels, keys):
        t, e = np.asarray(true[key], dtype=float), np.asarray(estimate[key], dtype=float)
        fin = np.isfinite(t) & np.isfinite(e)
        tn = t / np.max(t[fin]) if fin.any() else t
        en = e / np.max(e[fin]) if fin.any() else e
        pref = np.zeros(t.size, dtype=bool)
        pref[np.asarray(preferred[key], dtype=int)] = True
        ax.scatter(tn[fin & ~pref], en[fin & ~pref], s=10, color=COLOURS.get(key, "grey"), alpha=0.7, label="policies")
        ax.scatter(tn[fin & pref], en[fin & pref], s=24, color=COLOURS["preferred"], marker="D",
                   label="preferred (1st percentile)")
        ax.plot([0, 1], [0, 1], color="#888888", lw=0.8, ls="--")
        n_inf = int((~fin).sum())
        _finish(ax, f"{LABELS.get(key, key)}" + (f" ({n_inf} infinite)" if n_inf else ""),
                xlabel="true divergence / max", ylabel="mean estimate / max")
    return fig


def dagger_figure(ex: Any, ax: Axes | None = None) -> Figure:
    """Fig. 6: the DAgger counterexample: DAgger's TV objective against trajectory RKL for the two learners."""
    fig, ax = _fig_ax(ax, (4.2, 3.0))
    names = list(ex.learners)
    x = np.arange(len(names))
    ax.bar(x - 0.2, [ex.dagger_tv[n] for n in names], 0.4, color=COLOURS["tv"], label="DAgger objective T E[TV]")
    ax.bar(x + 0.2, [ex.rkl[n] for n in names], 0.4, color=COLOURS["rkl"], label="trajectory RKL")
    ax.set_xticks(x, [f"learner {n}\n(off track {ex.off_track[n]:.0%})" for n in names], fontsize=8)
    _finish(ax, "DAgger prefers the learner that leaves the track", ylabel="nats (RKL) / total variation")
    return fig


def landscape_figure(theta: np.ndarray, values: Mapping[str, np.ndarray],
                     minima: Mapping[str, Sequence[Mapping[str, Any]]],
                     ax: Axes | None = None) -> Figure:
    """The exact H3 landscape along the policy angle, local minima marked (filled: collapsed)."""
    fig, ax = _fig_ax(ax, (4.5, 3.0))
    for key, v in values.items():
        ax.plot(theta, v, color=COLOURS.get(key, "grey"), label=LABELS.get(key, key))
        for m in minima[key]:
            ax.scatter([m["theta"]], [m["value"]], color=COLOURS.get(key, "grey"), zorder=3,
                       facecolors=COLOURS.get(key, "grey") if m["kind"] == "collapsed" else "white")
    _finish(ax, "landscape: filled = collapsed minimum, open = covering", xlabel="policy angle theta (radians)",
            ylabel="divergence (nats)", title_size=9)
    return fig


#: Short tick labels of reading values.
_SHORT = {"uniform": "unif", "uniform_other": "other", "softmax": "soft"}


def h3_basins_figure(studies: Sequence[Mapping[str, Any]], keys: Sequence[str] = ("rkl", "js", "kl"),
                     axes: Any = None) -> Figure:
    """H3 basins per reading: the share of initial angles whose exact gradient flow ends collapsed,
    interpolating or balanced, stacked, one panel per problem (row) and divergence (column).

    Args:
        studies: :func:`~tabular_fdiv.paper.h3.h3_basin_study` results (one row of panels each).
        keys: the divergences, one column each.
        axes: ``axes[row][col]`` to draw into, else a new Figure.
    """
    outcomes = tuple(OUTCOME_COLOURS)
    n_rows, n_cols = len(studies), len(keys)
    if axes is None:
        width = max(3.0, 0.22 * max(len(st["rows"]) for st in studies) + 1.0)
        fig = Figure(figsize=(width * n_cols, 3.2 * n_rows), dpi=150, layout="constrained")
        axes = fig.subplots(n_rows, n_cols, squeeze=False, sharey=True)
    else:
        axes = np.asarray(axes, dtype=object).reshape(n_rows, n_cols)
        fig = axes[0, 0].figure
    for i, st in enumerate(studies):
        rows = st["rows"]
        x = np.arange(len(rows))
        space = list(st["space"])
        labels = ["/".join(_SHORT.get(str(r["reading"][c]), str(r["reading"][c])) for c in space)
                  + (" *" if r["default"] else "") for r in rows]
        env = st["env"] + (" (1-D slice)" if st.get("slice") else "")
        for j, key in enumerate(keys):
            ax = axes[i, j]
            bottom = np.zeros(len(rows))
            for o in outcomes:
                h = np.array([r["divergences"][key][o] for r in rows], dtype=float)
                ax.bar(x, h, 0.8, bottom=bottom, color=OUTCOME_COLOURS[o], label=o)
                bottom += h
            ax.set_xticks(x, labels, rotation=90, fontsize=5)
            ax.set_ylim(0, 1)
            ax.set_title(f"{env}, {LABELS.get(key, key)}", fontsize=9, color=COLOURS.get(key, "#000000"))
            _style(ax)
        axes[i, 0].set_ylabel("share of initial angles", fontsize=8)
        axes[i, 0].set_xlabel(" / ".join(space) + "  (*: default)", fontsize=7)
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, fontsize=7, frameon=False, loc="outside upper center", ncols=len(outcomes))
    return fig


def switch_points_figure(sp: Any, keys: Sequence[str] = ("rkl", "js", "kl"), ax: Axes | None = None) -> Figure:
    """The control-noise claim per noise model: the bandit's optimum along eps0 in [0, 0.5], one bar per
    (noise model, divergence), cut at the exact switch points (:class:`~tabular_fdiv.paper.h1.SwitchPoints`)."""
    noises = list(sp.result)
    fig, ax = _fig_ax(ax, (6.0, 0.45 * len(noises) * len(keys) + 1.2))
    colours = {"A": "#0072B2", "B": "#0072B2", "M": "#D55E00"}
    y, ticks, labels = 0.0, [], []
    for noise in noises:
        for key in keys:
            for iv in sp.intervals(noise, key):
                best = iv["optimum"]
                ax.barh(y, iv["hi"] - iv["lo"], left=iv["lo"], height=0.7, color=colours.get(best, "#999999"),
                        edgecolor="white", linewidth=0.5)
                if iv["hi"] - iv["lo"] > 0.04:
                    ax.text(0.5 * (iv["lo"] + iv["hi"]), y, best, ha="center", va="center", fontsize=6, color="white")
            for pt in sp.switch_points(noise, key):
                ax.text(pt["eps"], y + 0.42, f"{pt['eps']:.3f}", ha="center", va="bottom", fontsize=5)
            ticks.append(y)
            labels.append(f"{noise}: {LABELS.get(key, key)}")
            y += 1
        y += 0.6
    ax.set_yticks(ticks, labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0, 0.5)
    ax.set_xlabel("control noise eps0", fontsize=9)
    ax.set_title("bandit optimum against eps0 at the exact switch points\n(A: a mode, tied with B; M: the middle)",
                 fontsize=8)
    _style(ax)
    return fig


def readings_grid_figure(outcomes: Sequence[Any], rows: Sequence[str], cols: str, ax: Axes | None = None,
                         title: str = "") -> Figure:
    """A claim's readings as a grid: one cell per reading, coloured by whether the claim holds there.

    Args:
        outcomes: :class:`~tabular_fdiv.paper.readings.Outcome` records.
        rows: the reading's choices that index the grid's rows (joined), e.g. ``("layout", "slip", "noise")``.
        cols: the choice that indexes its columns, e.g. ``"horizon"``.
    """
    def row_key(o: Any) -> str:
        return " / ".join(str(o.reading[k]) for k in rows)

    row_keys = list(dict.fromkeys(row_key(o) for o in outcomes))
    col_keys = list(dict.fromkeys(o.reading[cols] for o in outcomes))
    fig, ax = _fig_ax(ax, (1.0 + 0.6 * len(col_keys), 0.8 + 0.28 * len(row_keys)))
    colour = {True: "#009E73", False: "#D55E00", None: "#BBBBBB"}
    for o in outcomes:
        i, j = row_keys.index(row_key(o)), col_keys.index(o.reading[cols])
        ax.add_patch(_cell(j, i, colour[o.holds], o.default))
    ax.set_xlim(-0.5, len(col_keys) - 0.5)
    ax.set_ylim(len(row_keys) - 0.5, -0.5)
    ax.set_xticks(range(len(col_keys)), [str(c) for c in col_keys], fontsize=7)
    ax.set_yticks(range(len(row_keys)), row_keys, fontsize=6)
    ax.set_xlabel(cols, fontsize=8)
    held = sum(bool(o.holds) for o in outcomes)
    ax.set_title(f"{title}: holds under {held} of {len(outcomes)} readings\n(green: holds; bold edge: the default)",
                 fontsize=8)
    for side in ("top", "right", "left", "bottom"):
        ax.spines[side].set_visible(False)
    return fig


def _cell(x: float, y: float, colour: str, bold: bool) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x - 0.45, y - 0.4), 0.9, 0.8, facecolor=colour, edgecolor="#000000" if bold else "white",
                     linewidth=1.5 if bold else 0.5)


def mujoco_figure(curves: Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]]],
                  references: Mapping[str, tuple[float, float]] | None = None) -> Figure:
    """Fig. 7: mean true episodic return over seeds against environment steps, per task (band: the 95% interval of
    the mean over seeds, :func:`~tabular_fdiv.runlogs.interval_curves`; none with one seed).

    Where any task is one of the paper's six, every one of the six gets a panel (``not run`` where there
    are no curves), in a grid of three columns, then any other task.  ``references`` maps a task to its
    expert's and a random policy's returns, drawn as dashed and dotted lines.
    """
    from matplotlib.ticker import FuncFormatter

    from .mujoco import PAPER_MUJOCO

    def key(task: str) -> str:
        return task.split("-v")[0]

    given = list(curves)
    tasks: list[tuple[str, str | None]] = [(t, t) for t in given]
    if any(key(t) in PAPER_MUJOCO for t in given):
        by_key = {key(t): t for t in given}
        tasks = [(by_key.get(k, k), by_key.get(k)) for k in PAPER_MUJOCO]
        tasks += [(t, t) for t in given if key(t) not in PAPER_MUJOCO]
    cols = min(3, max(1, len(tasks)))
    rows = -(-max(1, len(tasks)) // cols)
    fig = Figure(figsize=(3.0 * cols, 2.6 * rows), dpi=150, layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    for ax in axes[len(tasks):]:
        ax.set_axis_off()
    for ax, (title, task) in zip(axes, tasks):
        ax.set_title(title, fontsize=10)
        _style(ax)
        if task is None:
            ax.set_axis_off()
            ax.text(0.5, 0.5, "not run", ha="center", va="center", transform=ax.transAxes, fontsize=9, color="grey")
            continue
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1e3:g}k" if x else "0"))
        for k, (steps, mean, spread) in curves[task].items():
            ax.plot(steps, mean, color=COLOURS.get(k, "grey"), label=f"{LABELS.get(k, k)}-VIM")
            ax.fill_between(steps, mean - spread, mean + spread, color=COLOURS.get(k, "grey"), alpha=0.2)
        ref = (references or {}).get(task)
        if ref is not None:
            ax.axhline(ref[0], color="black", linestyle="--", linewidth=0.8, label="expert")
            ax.axhline(ref[1], color="black", linestyle=":", linewidth=0.8, label="random")
        ax.set_xlabel("environment steps", fontsize=9)
        ax.set_ylabel("episodic return", fontsize=9)
        ax.legend(fontsize=7, frameon=False)
    return fig


def plot_runs(runs: Sequence[Any]) -> Figure:
    """The paper's MuJoCo figure from logged run directories (CSV logs only: no torch needed), with the same
    95% band over seeds as Fig. 7 in ``fdiv reproduce`` (:func:`~tabular_fdiv.runlogs.interval_curves`)."""
    from ..mujoco.runlogs import expert_references, interval_curves

    return mujoco_figure(interval_curves(list(runs)), expert_references(list(runs)))
