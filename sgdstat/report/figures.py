"""Matplotlib figures of the per-material report. They only plot arrays they are given.

BRDF values are plotted in cube root (sr^-1/3), as in the seed's lobe plots.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = [
    "line_styles",
    "lobes",
    "fresnel_bands",
    "g1_bands",
    "residual_maps",
    "residual_autocorrelation",
    "holdout_coverage",
    "corner_plot",
    "model_errors",
]

CHANNEL_COLOURS = {"red": "#c0392b", "green": "#27ae60", "blue": "#2e59c9"}
PUBLISHED_STYLE = dict(color="k", ls=":", lw=1.2)
"""Line style of the published curves."""


def line_styles() -> dict:
    """Line style of every registered model (its spec's ``style``), then ``published``."""
    from sgdstat.models.registry import MODELS

    return {**{name: dict(spec.style) for name, spec in MODELS.items()},
            "published": PUBLISHED_STYLE}


def lobes(panels, *, cut_deg=None):
    """Incidence-plane lobes: one row per channel, one column per light angle.

    Parameters
    ----------
    panels : dict channel -> dict theta_i_deg -> dict
        Each inner dict holds ``theta_o_deg`` (n,), the signed viewing angles in degrees
        (ascending), and may hold ``data`` (n,), ``band`` (3, n) = (lo, median, hi) of
        the SGD posterior predictive, ``credible`` (2, n) = (lo, hi) of the SGD BRDF, and
        the curves of other models (by model name) and ``published`` (n,), drawn in
        :func:`line_styles`. Values in 1/sr.
    cut_deg : float, optional
        Grazing cut of the fits: viewing angles beyond it are shaded (not fitted).

    Returns
    -------
    matplotlib.figure.Figure
    """
    channels = list(panels)
    angles = list(next(iter(panels.values())))
    fig, axes = plt.subplots(
        len(channels), len(angles), figsize=(3.0 * len(angles), 2.4 * len(channels)),
        squeeze=False, sharex=True, layout="constrained",
    )
    for r, ch in enumerate(channels):
        col = CHANNEL_COLOURS.get(ch, "grey")
        for c, ti in enumerate(angles):
            ax = axes[r, c]
            cur = panels[ch][ti]
            theta_o_deg = np.asarray(cur["theta_o_deg"], float)
            if "band" in cur:
                lo, med, hi = np.cbrt(cur["band"])
                ax.fill_between(theta_o_deg, lo, hi, color=col, alpha=0.25, lw=0,
                                label="SGD predictive 95%")
                ax.plot(theta_o_deg, med, color=col, lw=1.4, label="SGD median")
            if "credible" in cur:
                lo, hi = np.cbrt(cur["credible"])
                ax.fill_between(theta_o_deg, lo, hi, color=col, alpha=0.6, lw=0,
                                label="SGD BRDF 95%")
            for name, style in line_styles().items():
                if name in cur:
                    ax.plot(theta_o_deg, np.cbrt(cur[name]), label=name, **style)
            if "data" in cur:
                ax.plot(theta_o_deg, np.cbrt(cur["data"]), ".", ms=2.5, color="0.3",
                        label="data")
            if cut_deg is not None:
                for lo_, hi_ in ((-90.0, -cut_deg), (cut_deg, 90.0)):
                    ax.axvspan(lo_, hi_, color="0.9", lw=0, zorder=0)
            ax.set_title(f"{ch}, θi = {ti:g}°", fontsize=9)
            ax.axvline(ti, color="0.8", lw=0.6)
            ax.set_xlim(theta_o_deg[0], theta_o_deg[-1])
            if c == 0:
                ax.set_ylabel("ρ^(1/3)  (sr^-1/3)")
            if r == len(channels) - 1:
                ax.set_xlabel("signed θo (deg)")
    axes[0, 0].legend(fontsize=6, loc="upper left")
    return fig


def fresnel_bands(theta_d_deg, bands):
    """Fresnel curves F(theta_d) with 95% bands, one line per channel.

    ``bands`` maps channel -> (3, n) array (lo, median, hi).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = plt.subplots(figsize=(4.5, 3.2), layout="constrained")
    for ch, (lo, med, hi) in bands.items():
        col = CHANNEL_COLOURS.get(ch, "grey")
        ax.fill_between(theta_d_deg, lo, hi, color=col, alpha=0.25, lw=0)
        ax.plot(theta_d_deg, med, color=col, label=ch)
    ax.set_xlabel("θd (deg)")
    ax.set_ylabel("F(θd)")
    ax.legend(fontsize=8)
    return fig


def g1_bands(curves):
    """Exact G1 and its approximation's 95% band near grazing, one panel per channel.

    The x axis is the angle to grazing, ``90° - θ``, on a log scale: G1 drops within a
    small fraction of a degree of grazing for the smoothest lobes.

    Parameters
    ----------
    curves : dict channel -> dict
        ``theta_deg`` (n,) angles in degrees below 90; ``band`` (3, n) = (lo, median,
        hi) of the fitted approximation over the posterior; ``exact`` (n,) exact G1 at
        the ML point; optionally ``exact_band`` (2, n) and ``published`` (n,) (the
        paper's approximation).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = plt.subplots(1, len(curves), figsize=(3.8 * len(curves), 3.1), squeeze=False,
                             layout="constrained")
    for ax, (ch, cur) in zip(axes[0], curves.items(), strict=True):
        col = CHANNEL_COLOURS.get(ch, "grey")
        x = 90.0 - np.asarray(cur["theta_deg"], float)
        keep = x > 0
        if "exact_band" in cur:
            lo, hi = cur["exact_band"]
            ax.fill_between(x[keep], lo[keep], hi[keep], color="0.6", alpha=0.35, lw=0,
                            label="exact 95%")
        lo, med, hi = cur["band"]
        ax.fill_between(x[keep], lo[keep], hi[keep], color=col, alpha=0.3, lw=0,
                        label="approx. 95%")
        ax.plot(x[keep], med[keep], color=col, lw=1.2, label="approx. median")
        ax.plot(x[keep], np.asarray(cur["exact"])[keep], "k-", lw=0.8, label="exact (ML)")
        if "published" in cur:
            ax.plot(x[keep], np.asarray(cur["published"])[keep], label="published approx.",
                    **PUBLISHED_STYLE)
        ax.set_xscale("log")
        ax.set_title(ch, fontsize=9)
        ax.set_xlabel("90° − θ (deg)")
        ax.set_ylim(-0.02, 1.02)
    axes[0, 0].set_ylabel("G1")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    return fig


def residual_maps(maps):
    """Mean cube-root residual over (theta_h, theta_d) per channel.

    ``maps`` maps channel -> 2-D array indexed [theta_h bin, theta_d bin] (NaN: no
    sample); one symmetric colour scale for all channels.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = plt.subplots(1, len(maps), figsize=(3.8 * len(maps), 3.2), squeeze=False,
                             layout="constrained")
    finite = [np.nanmax(np.abs(m)) for m in maps.values() if np.isfinite(m).any()]
    vmax = max(finite) if finite else 1.0
    for ax, (ch, m) in zip(axes[0], maps.items(), strict=True):
        im = ax.imshow(m.T, origin="lower", aspect="auto", cmap="RdBu_r", vmin=-vmax,
                       vmax=vmax, extent=(0, m.shape[0], 0, 90))
        ax.set_title(ch, fontsize=9)
        ax.set_xlabel("θh bin index (θh = (i/n)² · 90°)")
        ax.set_ylabel("θd (deg)")
    fig.colorbar(im, ax=axes[0].tolist(), label="cbrt(data) − cbrt(model)")
    return fig


AXES = ("θh", "θd", "φd")


def holdout_coverage(table, *, level: float, target=(0.90, 0.98)):
    """Held-out coverage per channel of each material, one panel per block.

    ``table`` is :func:`sgdstat.validate.validation_table`; dots: the posterior
    predictive band, crosses: the fit with its noise; the shaded band is ``target``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    blocks = list(dict.fromkeys(table["block"]))
    materials = list(dict.fromkeys(table["material"]))
    fig, axes = plt.subplots(1, len(blocks), figsize=(max(4.0, 0.5 * len(materials) + 2.0)
                                                      * len(blocks), 3.4), squeeze=False,
                             layout="constrained")
    x = {m: i for i, m in enumerate(materials)}
    for ax, block in zip(axes[0], blocks, strict=True):
        rows = table[table["block"] == block]
        ax.axhspan(*target, color="0.9", lw=0)
        ax.axhline(level, color="0.5", lw=0.8)
        for channel, part in rows.groupby("channel", sort=False):
            colour = CHANNEL_COLOURS.get(channel, "0.3")
            xs = np.array([x[m] for m in part["material"]])
            ax.plot(xs, part["coverage"], "o", color=colour, ms=4, label=f"{channel} posterior")
            ax.plot(xs, part["plugin_coverage"], "x", color=colour, ms=4, label=f"{channel} fit")
        ax.set_xticks(range(len(materials)), materials, rotation=60, ha="right", fontsize=7)
        ax.set_title(block, fontsize=9)
        ax.set_ylim(min(0.8, float(table[["coverage", "plugin_coverage"]].min().min()) - 0.02),
                    1.005)
    axes[0, 0].set_ylabel(f"held-out coverage of the {level:.0%} band")
    axes[0, 0].legend(fontsize=6, ncol=3, loc="lower left")
    return fig


def residual_autocorrelation(curves):
    """The misfit model's residual autocorrelation along each grid axis, per channel.

    ``curves`` maps channel -> list of three ``{"empirical": [...], "fitted": [...]}``
    (lags 1, 2, ...; ``None`` where no pair exists), as ``diagnostics.json`` stores them
    (``scale.misfit.autocorrelation``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.0), squeeze=False, layout="constrained")
    for a, ax in enumerate(axes[0]):
        for ch, axes_curves in curves.items():
            c = axes_curves[a]
            emp = np.array([np.nan if v is None else v for v in c["empirical"]], dtype=float)
            lags = np.arange(1, emp.size + 1)
            colour = CHANNEL_COLOURS.get(ch, "0.3")
            ax.plot(lags, emp, "o", ms=2.5, color=colour, label=f"{ch} residuals")
            ax.plot(lags, c["fitted"], "-", lw=1.0, color=colour, label=f"{ch} model")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_xlabel(f"lag along {AXES[a]} (bins)")
        ax.set_ylim(-0.5, 1.02)
    axes[0, 0].set_ylabel("autocorrelation")
    axes[0, 0].legend(fontsize=6, ncol=2, loc="upper right")
    return fig


CORNER_MARGINS_IN = (1.2, 1.2, 0.35, 0.3)
"""Left, bottom, right, top margins of :func:`corner_plot`, inches: room for the rotated
tick labels and axis labels (left, bottom) and the titles (top)."""


def corner_plot(samples, labels, truths=None, *, size_in: float = 7.0):
    """Corner plot of posterior draws with the ``corner`` package.

    Parameters
    ----------
    samples : ndarray, shape (S, d)
    labels : sequence of str, length d
    truths : sequence of float, optional
        Reference values drawn as lines (the report passes the ML point).
    size_in : float
        Side of the square figure, inches (``corner`` would otherwise grow it with
        ``d``).

    Returns
    -------
    matplotlib.figure.Figure

    Notes
    -----
    Each axis spans its draws (``corner``'s default). A parameter whose draws are all
    equal (a posterior pinned to a bound, as in split or stuck ensembles) gets a span of
    ``1e-6`` of its value around it, where ``corner`` would raise.
    """
    import corner

    samples = np.asarray(samples, dtype=float)
    lo, hi = np.nanmin(samples, axis=0), np.nanmax(samples, axis=0)
    pad = np.where(hi > lo, 0.0, np.maximum(1e-6 * np.abs(lo), 1e-12))
    fig = plt.figure(figsize=(size_in, size_in))
    corner.corner(samples, labels=labels, truths=truths, quantiles=(0.025, 0.5, 0.975),
                  range=list(zip(lo - pad, hi + pad, strict=True)),
                  show_titles=True, title_fmt=".3g", title_kwargs={"fontsize": 7},
                  label_kwargs={"fontsize": 8}, labelpad=0.5, max_n_ticks=3, fig=fig)
    # labelpad (axes fraction) keeps the axis labels clear of the rotated tick labels;
    # corner's margins are scaled for its own (larger) figure size: set them in inches
    left, bottom, right, top = (m / size_in for m in CORNER_MARGINS_IN)
    fig.subplots_adjust(left=left, bottom=bottom, right=1.0 - right, top=1.0 - top)
    return fig


def model_errors(materials, errors, converged):
    """Error of every model per material, in the given order, with the SGD posterior's
    convergence per channel (like the comparison plots of Bagher et al. 2012).

    Parameters
    ----------
    materials : sequence of str, length n
        Material names, in the order they are plotted.
    errors : mapping of str to array_like, shape (n, n_channels)
        Model name to its per-channel error (cube-root RMS); lines join the channel means.
    converged : array_like of bool, shape (n, n_channels)
        Whether each channel's SGD posterior converged: SGD's channel errors are drawn as
        grey dots where it did and red crosses where it did not.

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(materials)
    x = np.arange(n)
    converged = np.asarray(converged, dtype=bool)
    fig, ax = plt.subplots(figsize=(min(max(4.0 + 0.11 * n, 6.0), 16.0), 3.6),
                           layout="constrained")
    styles = line_styles()
    for model, err in errors.items():
        err = np.asarray(err, dtype=float)
        style = styles.get(model, {})
        ax.plot(x, err.mean(axis=1), marker=".", ms=4, label=model, **style)
        if model == "sgd":
            xs = np.broadcast_to(x[:, None], err.shape)
            ax.scatter(xs[converged], err[converged], s=6, color="0.6", zorder=3,
                       label="sgd channel, converged")
            ax.scatter(xs[~converged], err[~converged], s=28, marker="x", color="#d00",
                       zorder=4, label="sgd channel, not converged")
    ax.set_yscale("log")
    ax.set_xticks(x, materials, rotation=90, fontsize=6 if n > 30 else 8)
    ax.set_xlim(-0.5, n - 0.5)
    ax.set_ylabel("cube-root RMS error (sr$^{-1/3}$)")
    ax.grid(axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=7, ncols=2, loc="upper left")  # the low errors of the sorted start
    return fig
