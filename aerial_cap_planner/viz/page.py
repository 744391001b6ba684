"""One self-contained HTML page of a plotly figure: opens from disk, no server, no network.

plotly.js (from the plotly package on PyPI) is embedded gzip-compressed and base64-encoded, and unpacked by the
browser's DecompressionStream before the figure is drawn: plain, plotly.js alone is 4.8 MB of the page's 5 MB
budget, compressed 2.0 MB. The page exposes its animation state as `window.aerialCapView` = {ready, frames,
frame, playing, error} and as data attributes of <body> (`data-ready`, `data-frame`, `data-frames`), updated on
every animation frame: what a test (or a script) reads to know the page drew and where the animation is.
"""
from __future__ import annotations

import base64
import functools
import gzip
import html
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class PageInfo:
    """What write_page wrote: the file, its size and the number of animation frames."""
    path: Path
    bytes: int
    frames: int


@functools.lru_cache(maxsize=1)
def _packed_plotly_js() -> str:
    from plotly.offline import get_plotlyjs
    return base64.b64encode(gzip.compress(get_plotlyjs().encode("utf-8"), compresslevel=9, mtime=0)).decode("ascii")


_STYLE = """
html, body { margin: 0; height: 100%; font-family: system-ui, -apple-system, "Segoe UI", sans-serif; }
body { display: flex; flex-direction: column; }
header { padding: 6px 12px; border-bottom: 1px solid #ddd; background: #fafafa; font-size: 13px; color: #333; }
header h1 { font-size: 16px; margin: 0 0 2px 0; }
header p { margin: 1px 0; }
#view { flex: 1; min-height: 420px; }
#status { color: #b00020; }
"""

_SCRIPT = """
(async function () {
  const view = window.aerialCapView = {ready: false, frames: 0, frame: 0, playing: false, error: null};
  const body = document.body;
  const status = document.getElementById('status');
  try {
    if (typeof DecompressionStream === 'undefined') {
      throw new Error('this browser has no DecompressionStream (needed to unpack plotly.js); use a current one');
    }
    const packed = atob(document.getElementById('plotly-js').textContent.trim());
    const bytes = new Uint8Array(packed.length);
    for (let i = 0; i < packed.length; i++) bytes[i] = packed.charCodeAt(i);
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream('gzip'));
    const library = document.createElement('script');
    library.text = await new Response(stream).text();
    document.head.appendChild(library);
    const figure = JSON.parse(document.getElementById('figure').textContent);
    const gd = document.getElementById('view');
    const frames = figure.frames || [];
    await Plotly.newPlot(gd, figure.data, figure.layout, {responsive: true, displaylogo: false});
    if (frames.length) await Plotly.addFrames(gd, frames);
    view.frames = frames.length;
    body.dataset.frames = String(frames.length);
    const show = (name) => { view.frame = Number(name); body.dataset.frame = String(name); };
    gd.on('plotly_animatingframe', (event) => { view.playing = true; show(event.name); });
    gd.on('plotly_animated', () => { view.playing = false; });
    gd.on('plotly_animationinterrupted', () => { view.playing = false; });
    gd.on('plotly_sliderchange', (event) => { if (event.step && event.step.args) show(event.step.args[0][0]); });
    show(0);
    view.ready = true;
    body.dataset.ready = 'true';
  } catch (error) {
    view.error = String(error);
    status.textContent = 'The figure could not be drawn: ' + error;
    throw error;
  }
})();
"""


def write_page(figure, path: Path, title: str, lines: tuple[str, ...] = ()) -> PageInfo:
    """Write `figure` (a plotly Figure, frames included) as one HTML file with a header: `title` and `lines` of
    plain text (escaped here)."""
    path = Path(path)
    data = figure.to_json()
    # The JSON sits in a <script> element: no "</" may end it early (plotly already writes "/" as \\u002f).
    data = data.replace("</", "<\\/")
    header = "".join(f"<p>{html.escape(line)}</p>" for line in lines)
    page = (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        f"<title>{html.escape(title)}</title>\n"
        f"<style>{_STYLE}</style>\n</head>\n<body>\n"
        f"<header><h1>{html.escape(title)}</h1>{header}<p id=\"status\"></p></header>\n"
        "<div id=\"view\"></div>\n"
        f"<script id=\"plotly-js\" type=\"application/octet-stream\">{_packed_plotly_js()}</script>\n"
        f"<script id=\"figure\" type=\"application/json\">{data}</script>\n"
        f"<script>{_SCRIPT}</script>\n</body>\n</html>\n"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return PageInfo(path, path.stat().st_size, len(figure.frames or ()))
