"""What every figure shares: the activation colours, the run's title, the snapshot times, label
placement, trimmed heights and axis limits, and saving (format from the extension, resolution, atomic)."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..trajectory import Trajectory

ACTIVATION_CMAP = "coolwarm"
"""Blue for segments not yet activated, red for fully activated ones (as in Y05 Fig. 6)."""


def snapshot_indices(t: np.ndarray, n_snapshots: int) -> np.ndarray:
    """Indices of ``n_snapshots`` output times spread evenly over the run."""
    check_snapshot_count(n_snapshots)
    return np.unique(np.round(np.linspace(0, len(t) - 1, n_snapshots)).astype(int))


def run_title(trajectory: Trajectory) -> str:
    """The run's parameters in one line (muscle model, segments, wave, front, shear viscosity, status)."""
    meta = trajectory.metadata
    parts = []
    params = meta.get("params") if isinstance(meta.get("params"), dict) else {}
    if "muscle" in params:
        parts.append(f"{params['muscle'].get('model', '?')} muscles")
    parts.append(f"{trajectory.n_segments} segments")
    wave = (meta.get("activation") or {}).get("wave") if isinstance(meta.get("activation"), dict) else None
    if isinstance(wave, dict):
        parts.append(f"ac_a {wave.get('ac_a', float('nan')):g}, ac_t {wave.get('ac_t', float('nan')):g} s")
        parts.append(f"{wave.get('profile', '?')} front")
    elif isinstance(meta.get("activation"), dict):
        parts.append(f"{meta['activation'].get('kind', 'custom')} activation")
    shear = params.get("muscle", {}).get("shear_viscosity", 0.0) if params else 0.0
    if shear:
        parts.append(f"shear viscosity {shear:g} N s/m$^2$")
    if trajectory.status != "success":
        parts.append(f"{trajectory.status} at {trajectory.t[-1]:.3g} s")
    return ", ".join(parts)


def check_snapshot_count(n_snapshots: int) -> None:
    """Refuse a frame count that is not a count >= 1 (0 would draw an empty figure without a word)."""
    if isinstance(n_snapshots, bool) or not isinstance(n_snapshots, int | np.integer) or n_snapshots < 1:
        from ..parameters import ParameterError

        raise ParameterError(f"n_snapshots = {n_snapshots!r} is out of range: use an integer >= 1")


def reach_indices(trajectory: Trajectory, n_snapshots: int) -> np.ndarray:
    """``n_snapshots`` output times from 0 to the extension time (Y05 Fig. 7A shows the reach, not the
    straight arm after it), or over the whole run if the arm never straightens."""
    from ..analysis import extension_time

    check_snapshot_count(n_snapshots)
    ext = extension_time(trajectory) if len(trajectory.t) > 1 else None
    last = len(trajectory.t) - 1 if ext is None else int(np.searchsorted(trajectory.t, ext - 1e-12))
    return np.unique(np.round(np.linspace(0, last, n_snapshots)).astype(int))


def _text_box(label, renderer):
    """The label's own text box on the canvas (an annotation's extent would include its leader line)."""
    return matplotlib.text.Text.get_window_extent(label, renderer).expanded(1.08, 1.25)


def separate_labels(ax, labels: list, max_tries: int = 60) -> None:
    """Shift annotation labels up or down (alternately, further each try) until no two overlap on the canvas."""
    renderer = ax.figure.canvas.get_renderer()
    placed = []
    for label in labels:
        x0, y0 = label.xyann
        step = _text_box(label, renderer).height * 72.0 / ax.figure.dpi
        for k in range(max_tries):
            shift = (k + 1) // 2 * step * (1 if k % 2 else -1)
            label.xyann = (x0, y0 + shift)
            box = _text_box(label, renderer)
            if not any(box.overlaps(other) for other in placed):
                break
        placed.append(_text_box(label, renderer))


def figure_format(path) -> str:
    """The image format named by a file's extension; ParameterError if matplotlib cannot write it."""
    from ..parameters import ParameterError

    fmt = str(path).rsplit(".", 1)[-1].lower() if "." in str(path) else ""
    supported = sorted(matplotlib.figure.Figure().canvas.get_supported_filetypes())
    if fmt not in supported:
        raise ParameterError(
            f"figure file {str(path)!r} has no known image extension: use one of {', '.join(supported)}"
        )
    return fmt


FIGURE_DPI = 120
"""Default resolution of raster figures [dots per inch] (screen and docs; journals ask for 300, see ``--dpi``)."""


def check_dpi(dpi: float) -> None:
    """Refuse a resolution outside 10-1200 dots per inch, naming ``--dpi``."""
    from ..parameters import ParameterError

    if not 10 <= dpi <= 1200:
        raise ParameterError(f"--dpi = {dpi!r} is out of range: use a number >= 10 and <= 1200 (journals: 300)")


def save_figure(fig: Figure, path, dpi: float = FIGURE_DPI) -> None:
    """Save a figure atomically (format from the extension) at ``dpi`` dots per inch (raster formats) and close it."""
    from ..trajectory import atomic_write

    try:
        check_dpi(dpi)
        fmt = figure_format(path)
    except Exception:
        plt.close(fig)
        raise

    def write(tmp: str) -> None:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=fmt)

    atomic_write(path, write)
    plt.close(fig)


def emptiest_corner(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> str:
    """The corner of the box ``lo``-``hi`` that the arm visits least over ``points`` (T, N, 2), for a
    legend that does not hide it (the upper left holds the animation's clock)."""
    xy = (points.reshape(-1, 2) - lo) / np.maximum(hi - lo, 1e-12)  # [0, 1] across the axis
    corners = {"lower left": (0, 0), "lower right": (1, 0), "upper right": (1, 1)}

    def visits(corner: tuple[int, int]) -> int:
        near_x = xy[:, 0] <= 0.35 if corner[0] == 0 else xy[:, 0] >= 0.65
        near_y = xy[:, 1] <= 0.3 if corner[1] == 0 else xy[:, 1] >= 0.7
        return int(np.count_nonzero(near_x & near_y))

    return min(corners, key=lambda name: visits(corners[name]))


def trim_height(fig: Figure, ax) -> None:
    """Shorten ``fig`` by the height its equal-aspect axis ``ax`` leaves empty in its slot (the band
    the layout would otherwise put between the title and the axis)."""
    for _ in range(2):  # the layout is redone at the new height; twice is enough to settle
        fig.canvas.draw()
        slot, box = ax.get_position(original=True), ax.get_position()
        spare = (slot.height - box.height) * fig.get_figheight()  # [in]
        if spare < 0.05:
            return
        fig.set_figheight(fig.get_figheight() - 0.95 * spare)


def outline_limits(points: np.ndarray, extra: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The axis limits [m] that hold ``points`` (..., 2) and the finite rows of ``extra`` (N, 2), padded by 5%."""
    xy = points.reshape(-1, 2)
    if extra is not None and np.isfinite(extra).any():
        xy = np.vstack([xy, extra[np.all(np.isfinite(extra), axis=1)]])
    lo, hi = xy.min(0), xy.max(0)
    pad = 0.05 * float((hi - lo).max() or 1.0)
    return lo - pad, hi + pad
