"""An interactive viewer of one run as a single self-contained HTML file (``octo-arm view``).

The file holds everything: the run's frames as JSON, plain JavaScript and an SVG drawing, no
server, no network, no library. It shows the arm's compartments coloured by activation (the
colours of :data:`octo_casadi.plotting.ACTIVATION_CMAP`), the bend point and its path so far,
a time slider, a play button and a playback-speed choice (real time by default). Opening the
file with ``#frame=K`` shows output time K (used by the tests; handy for sharing a moment).
"""

from __future__ import annotations

import html
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .analysis import BendPoint
    from .trajectory import Trajectory

__all__ = ["viewer_html", "write_viewer"]

PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>__TITLE__</title>
<style>
  body { font-family: system-ui, sans-serif; margin: 1em 2em; color: #222; }
  h1 { font-size: 1.1em; font-weight: 600; margin: 0 0 0.2em 0; }
  p.sub { margin: 0 0 0.8em 0; color: #555; font-size: 0.9em; }
  #controls { display: flex; gap: 0.8em; align-items: center; margin: 0.5em 0; }
  #time { flex: 1; }
  #clock { font-variant-numeric: tabular-nums; min-width: 7em; }
  svg { border: 1px solid #ccc; background: #fff; }
  .tick { font-size: 11px; fill: #444; }
</style>
</head>
<body>
<h1>__TITLE__</h1>
<p class="sub">__SUBTITLE__</p>
<svg id="arm" width="__W__" height="__H__" viewBox="0 0 __W__ __H__"></svg>
<div id="controls">
  <button id="play" type="button">Play</button>
  <input id="time" type="range" min="0" max="__LAST__" value="0" step="1" aria-label="output time">
  <span id="clock">t = 0.000 s</span>
  <label>speed <select id="speed">
    <option value="0.1">0.1 x</option><option value="0.25">0.25 x</option>
    <option value="0.5">0.5 x</option><option value="1" selected>1 x (real time)</option>
  </select></label>
</div>
<script id="run-data" type="application/json">__DATA__</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("run-data").textContent);
const NS = "http://www.w3.org/2000/svg";
const svg = document.getElementById("arm");
const slider = document.getElementById("time");
const clock = document.getElementById("clock");
const button = document.getElementById("play");
const speed = document.getElementById("speed");
function el(name, attrs, parent) {
  const e = document.createElementNS(NS, name);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  (parent || svg).appendChild(e);
  return e;
}
const sx = x => D.margin + (x - D.lo[0]) * D.scale;
const sy = y => D.height - D.margin - (y - D.lo[1]) * D.scale;
for (const tk of D.xticks) {
  el("line", {x1: sx(tk), x2: sx(tk), y1: D.height - D.margin, y2: D.height - D.margin + 5, stroke: "#444"});
  const label = el("text", {x: sx(tk), y: D.height - D.margin + 18, "text-anchor": "middle", class: "tick"});
  label.textContent = tk.toFixed(2);
}
for (const tk of D.yticks) {
  el("line", {x1: D.margin - 5, x2: D.margin, y1: sy(tk), y2: sy(tk), stroke: "#444"});
  el("text", {x: D.margin - 8, y: sy(tk) + 4, "text-anchor": "end", class: "tick"}).textContent = tk.toFixed(2);
}
el("text", {x: D.width / 2, y: D.height - 6, "text-anchor": "middle", class: "tick"}).textContent = "x [m]";
el("text", {x: 14, y: D.height / 2, "text-anchor": "middle", class: "tick",
            transform: `rotate(-90 14 ${D.height / 2})`}).textContent = "y [m]";
const grad = el("linearGradient", {id: "cmap"}, el("defs", {}));
D.cmap.forEach((c, i) => el("stop", {offset: (i / (D.cmap.length - 1)).toFixed(3), "stop-color": c}, grad));
el("rect", {x: D.width - 200, y: 10, width: 150, height: 10, fill: "url(#cmap)", stroke: "#888"});
el("text", {x: D.width - 200, y: 34, class: "tick"}).textContent = "0";
el("text", {x: D.width - 50, y: 34, "text-anchor": "end", class: "tick"}).textContent = "1";
el("text", {x: D.width - 125, y: 34, "text-anchor": "middle", class: "tick"}).textContent = "activation [-]";
const segments = [];
for (let i = 0; i < D.n; i++) {
  segments.push(el("polygon", {stroke: "#000", "stroke-width": 0.6, "data-segment": i + 1}));
}
const trail = el("polyline", {id: "trail", fill: "none", stroke: "#000", "stroke-width": 1.2});
const dot = el("circle", {id: "bend", r: 5, fill: "gold", stroke: "#000", visibility: "hidden"});
function colour(a) {
  const k = Math.max(0, Math.min(D.cmap.length - 1, Math.round(a * (D.cmap.length - 1))));
  return D.cmap[k];
}
function show(k) {
  k = Math.max(0, Math.min(D.t.length - 1, k | 0));
  const v = D.ventral[k], d = D.dorsal[k];
  for (let i = 0; i < D.n; i++) {
    const p = [v[i], v[i + 1], d[i + 1], d[i]].map(q => sx(q[0]).toFixed(2) + "," + sy(q[1]).toFixed(2));
    segments[i].setAttribute("points", p.join(" "));
    segments[i].setAttribute("fill", colour(D.activation[k][i]));
  }
  const path = [];
  for (let j = 0; j <= k; j++) {
    if (D.bend[j]) path.push(sx(D.bend[j][0]).toFixed(2) + "," + sy(D.bend[j][1]).toFixed(2));
  }
  trail.setAttribute("points", path.join(" "));
  if (D.bend[k]) {
    dot.setAttribute("cx", sx(D.bend[k][0]));
    dot.setAttribute("cy", sy(D.bend[k][1]));
    dot.setAttribute("visibility", "visible");
  } else {
    dot.setAttribute("visibility", "hidden");
  }
  clock.textContent = "t = " + D.t[k].toFixed(3) + " s";
  svg.setAttribute("data-frame", k);
  slider.value = k;
}
slider.addEventListener("input", () => show(+slider.value));
let playing = false, start = 0, t0 = 0;
function step(now) {
  if (!playing) return;
  const t = t0 + (now - start) / 1000 * (+speed.value);
  let k = +slider.value;
  while (k < D.t.length - 1 && D.t[k + 1] <= t) k++;
  show(k);
  if (k >= D.t.length - 1) { playing = false; button.textContent = "Play"; return; }
  requestAnimationFrame(step);
}
button.addEventListener("click", () => {
  playing = !playing;
  button.textContent = playing ? "Pause" : "Play";
  if (playing) {
    if (+slider.value >= D.t.length - 1) show(0);
    t0 = D.t[+slider.value]; start = performance.now();
    requestAnimationFrame(step);
  }
});
speed.addEventListener("change", () => { t0 = D.t[+slider.value]; start = performance.now(); });
const m = /frame=(\\d+)/.exec(location.hash);
if (m) { slider.value = m[1]; slider.dispatchEvent(new Event("input")); } else { show(0); }
</script>
</body>
</html>
"""


def _ticks(lo: float, hi: float) -> list[float]:
    span = hi - lo
    step = 10 ** np.floor(np.log10(span / 4)) if span > 0 else 1.0
    for factor in (1, 2, 5, 10):
        if span / (step * factor) <= 6:
            step *= factor
            break
    return [float(x) for x in np.arange(np.ceil(lo / step) * step, hi + 1e-12, step)]


def viewer_html(trajectory: Trajectory, *, bend: BendPoint | None = None, width: int = 900) -> str:
    """The viewer page of ``trajectory`` as a string (see the module docstring)."""
    import matplotlib

    from .analysis import bend_point
    from .plotting import ACTIVATION_CMAP, run_title

    tr = trajectory
    bend = bend if bend is not None else (bend_point(tr) if len(tr.t) > 2 else None)
    xy = np.concatenate([tr.ventral.reshape(-1, 2), tr.dorsal.reshape(-1, 2)])
    lo, hi = xy.min(0), xy.max(0)
    pad = 0.05 * float((hi - lo).max() or 1.0)
    lo, hi = lo - pad, hi + pad
    margin = 50
    scale = (width - 2 * margin) / float(hi[0] - lo[0])
    height = int(min(max((hi[1] - lo[1]) * scale + 2 * margin, 260), 900))
    cmap = matplotlib.colormaps[ACTIVATION_CMAP]
    present = bend.present if bend is not None else np.zeros(len(tr.t), bool)

    def r(a: np.ndarray) -> list:
        return np.round(a, 6).tolist()

    data = {
        "t": r(tr.t),
        "n": tr.n_segments,
        "ventral": r(tr.ventral),
        "dorsal": r(tr.dorsal),
        "activation": r(tr.activation),
        "bend": [r(bend.position[i]) if present[i] else None for i in range(len(tr.t))],
        "lo": r(lo),
        "scale": scale,
        "margin": margin,
        "width": width,
        "height": height,
        "xticks": _ticks(float(lo[0]), float(hi[0])),
        "yticks": _ticks(float(lo[1]), float(hi[1])),
        "cmap": [matplotlib.colors.to_hex(cmap(x)) for x in np.linspace(0, 1, 65)],
    }
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    title = html.escape(f"octo_casadi run: {run_title(tr)}")
    sub = html.escape(
        f"{len(tr.t)} output times, {tr.t[0]:g} to {tr.t[-1]:g} s; compartments coloured by activation, "
        "the gold dot is the bend point and the line its path so far"
    )
    page = PAGE
    for key, value in (("__TITLE__", title), ("__SUBTITLE__", sub), ("__W__", str(width)), ("__H__", str(height))):
        page = page.replace(key, value)
    return page.replace("__LAST__", str(len(tr.t) - 1)).replace("__DATA__", payload)


def write_viewer(trajectory: Trajectory, path: str | os.PathLike, **options) -> Path:
    """Write the viewer page of ``trajectory`` to ``path`` (.html), atomically; ``options``: see :func:`viewer_html`."""
    from .trajectory import atomic_write

    page = viewer_html(trajectory, **options)

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(page)

    return atomic_write(path, write)
