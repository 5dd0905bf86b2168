"""The index page at scale: 100 fake materials (tables, render PNGs, reports), thumbnails,
the error figure and the page's weight, and, where Debian's ``chromium`` is installed, the
page loaded in headless Chromium over a loopback HTTP server (load time, bytes fetched,
lazy thumbnails).
"""

from __future__ import annotations

import functools
import http.server
import json
import re
import shutil
import subprocess
import tempfile
import threading

import numpy as np
import pandas as pd
import pytest
from matplotlib import image as mpimg

from sgdstat.data.reference import CHANNELS
from sgdstat.render.compare import save_image
from sgdstat.report.index import (
    THUMBNAIL_SIZE,
    index_page,
    summary_figure,
    write_thumbnail,
    write_thumbnails,
)

MODELS = ["sgd", "beckmann", "ggx"]
N_MATERIALS = 100
RENDER_SIZE = 256  # the render rule's default image side
LABELS = ["data", "sgd"]


def sphere(size, seed):
    """A sphere-like sRGB image: a shaded disc with a highlight and Monte Carlo-like noise."""
    rng = np.random.default_rng(seed)
    y, x = (np.mgrid[0:size, 0:size] + 0.5) / size * 2 - 1
    r2 = x**2 + y**2
    z = np.sqrt(np.clip(1 - r2, 0, None))
    shade = 0.15 + 0.6 * z + 0.8 * np.exp(-((x + 0.3) ** 2 + (y + 0.3) ** 2) / 0.01)
    img = shade[..., None] * rng.uniform(0.2, 1.0, 3) + rng.normal(0, 0.03, (size, size, 3))
    return np.where((r2 <= 1)[..., None], np.clip(img, 0, 1), 0.0)


def fake_tables(n, seed=0):
    """``sgd_params`` and ``model_comparison`` of ``n`` materials with renders; every
    seventh material has a non-converged green channel."""
    rng = np.random.default_rng(seed)
    materials = [f"material-{i:03d}" for i in range(n)]
    keys = {"material": np.repeat(materials, 3), "channel": list(CHANNELS) * n}
    converged = np.ones(3 * n, bool)
    converged[1::21] = False
    sgd = pd.DataFrame({**keys, "converged": converged,
                        "posterior_reason": np.where(converged, "converged", "too short")})
    comp = pd.DataFrame(keys)
    base = np.repeat(rng.lognormal(-3.5, 0.6, n), 3)
    for m, factor in zip(MODELS, [1.0, 1.6, 1.3], strict=True):
        comp[f"{m}_cbrt_rms"] = base * factor * rng.uniform(0.9, 1.1, 3 * n)
        comp[f"{m}_mean_delta_e"] = np.repeat(rng.uniform(0.5, 8, n), 3)
    comp["best_cbrt_rms"] = "sgd"
    comp["best_bic"] = "sgd"
    comp["best_mean_delta_e"] = "sgd"
    return sgd, comp


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """A results folder of 100 fake materials and its index page."""
    root = tmp_path_factory.mktemp("results")
    sgd, comp = fake_tables(N_MATERIALS)
    images, reports = {}, {}
    for i, material in enumerate(sgd["material"].unique()):
        folder = root / "renders" / material / "images"
        folder.mkdir(parents=True)
        for j, label in enumerate(LABELS):
            save_image(sphere(RENDER_SIZE, 10 * i + j), folder / f"{label}.png")
        images[material] = folder
        reports[material] = root / "reports" / f"{material}.html"
    thumbnails = write_thumbnails(images, LABELS, root / "thumbnails")
    html = index_page(sgd, comp, reports, MODELS, base=root, thumbnails=thumbnails)
    (root / "index.html").write_text(html, encoding="utf-8")
    return {"root": root, "html": html, "sgd": sgd, "comp": comp, "thumbnails": thumbnails}


def test_thumbnail_is_a_box_average_never_enlarged(tmp_path):
    img = np.zeros((256, 256, 3))
    img[:, 1::2] = 1.0  # alternating columns average to grey
    save_image(img, tmp_path / "a.png")
    small = mpimg.imread(write_thumbnail(tmp_path / "a.png", tmp_path / "t.png"))
    assert small.shape[:2] == (THUMBNAIL_SIZE, THUMBNAIL_SIZE)
    assert np.allclose(small[..., :3], 0.5, atol=1 / 255)
    save_image(np.full((48, 48, 3), 0.25), tmp_path / "b.png")
    assert mpimg.imread(write_thumbnail(tmp_path / "b.png", tmp_path / "u.png")).shape[:2] == (
        48, 48)


def test_every_material_has_a_row_with_lazy_thumbnails(site):
    html = site["html"]
    rows = re.findall(r"<tr(?: class=\"flag\")?><td><a href=\"reports/([\w-]+)\.html\">", html)
    assert rows == list(site["sgd"]["material"].unique())
    for material in rows:
        for label in LABELS:
            assert (f'<img class="thumb" src="thumbnails/{material}-{label}.png" loading="lazy" '
                    f'width="{THUMBNAIL_SIZE}" height="{THUMBNAIL_SIZE}"') in html
    n_flagged = int((~site["sgd"]["converged"]).sum())
    assert len(re.findall(r'<tr class="flag">', html)) == n_flagged
    assert f"{n_flagged} posterior channels not converged" in html
    assert html.count("data:image/png;base64,") == 1  # only the error figure is embedded


def test_page_stays_light_at_100_materials(site):
    """The HTML (with its embedded figure) under 300 kB, each thumbnail under 16 kB."""
    html_bytes = len(site["html"].encode("utf-8"))
    sizes = [p.stat().st_size for t in site["thumbnails"].values() for p in t.values()]
    assert len(sizes) == N_MATERIALS * len(LABELS)
    assert html_bytes < 300_000, html_bytes
    assert max(sizes) < 16_000, max(sizes)


def test_summary_figure_sorts_materials_and_marks_flagged_channels(site):
    import matplotlib.pyplot as plt

    sgd, comp = site["sgd"], site["comp"]
    fig = summary_figure(sgd, comp, MODELS)
    ax = fig.axes[0]
    names = [t.get_text() for t in ax.get_xticklabels()]
    mean_sgd = comp.groupby("material")["sgd_cbrt_rms"].mean()
    assert names == list(mean_sgd.sort_values().index)
    lines = {line.get_label(): line.get_ydata() for line in ax.get_lines()}
    assert np.allclose(lines["sgd"], mean_sgd.sort_values().to_numpy())
    assert set(lines) == set(MODELS)
    crosses = next(c for c in ax.collections if c.get_label() == "sgd channel, not converged")
    dots = next(c for c in ax.collections if c.get_label() == "sgd channel, converged")
    n_bad = int((~sgd["converged"]).sum())
    assert len(crosses.get_offsets()) == n_bad
    assert len(dots.get_offsets()) == len(sgd) - n_bad
    plt.close(fig)


MEASURE = """<!DOCTYPE html><html><body>
<iframe id="page" src="index.html" style="width:1280px;height:900px;border:0"></iframe>
<script>
document.getElementById("page").onload = function () {
  const w = this.contentWindow;
  const nav = w.performance.getEntriesByType("navigation")[0];
  const res = w.performance.getEntriesByType("resource");
  document.body.setAttribute("data-measure", JSON.stringify({
    load_ms: w.performance.now(), dom_ms: nav.domContentLoadedEventEnd,
    html_bytes: nav.encodedBodySize, n_images: res.length,
    image_bytes: res.reduce((s, r) => s + r.encodedBodySize, 0)}));
};
</script></body></html>"""


def chromium_measure(root):
    """Load ``root/index.html`` in headless Chromium from a loopback HTTP server; return
    the time to its load event (ms), its HTML bytes and the images (number, bytes) fetched
    by then."""
    (root / "measure.html").write_text(MEASURE)
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    handler = functools.partial(Quiet, directory=str(root))
    with http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler) as server:
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        with tempfile.TemporaryDirectory() as profile:
            proc = subprocess.run(
                ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
                 # headless Chromium loads lazy images eagerly unless told not to
                 "--blink-settings=lazyLoadEnabled=true", "--window-size=1300,950",
                 "--dump-dom",
                 f"http://127.0.0.1:{server.server_address[1]}/measure.html"],
                capture_output=True, text=True, timeout=120)
        server.shutdown()
    match = re.search(r'data-measure="([^"]*)"', proc.stdout)
    assert match, proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(match.group(1).replace("&quot;", '"'))


@pytest.mark.skipif(shutil.which("chromium") is None,
                    reason="no chromium (apt-get install chromium)")
def test_chromium_loads_the_100_material_index_quickly_and_lazily(site):
    """Headless Chromium: the page reaches its load event in under 5 s (0.3-0.9 s measured
    on this 2-core machine) without waiting for every thumbnail: eager images delay the
    load event (started without lazy loading, Chromium fetches all of them first), lazy
    ones do not."""
    m = chromium_measure(site["root"])
    print(f"index at {N_MATERIALS} materials in headless Chromium: {m}")
    assert m["html_bytes"] == len(site["html"].encode("utf-8"))
    assert m["n_images"] < N_MATERIALS * len(LABELS)
    assert m["load_ms"] < 5000


def test_the_page_states_how_often_the_published_parameters_are_inside():
    from sgdstat.report.index import interval_sentence

    vs = pd.DataFrame({"parameter": ["rho_d", "alpha", "rho_d", "alpha"],
                       "in_eti95": [True, True, False, True]})
    text = interval_sentence(vs)
    assert "in 3 of 4 rows (75%)" in text
    assert "rho_d 50%, alpha 100%" in text
