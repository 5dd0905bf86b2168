"""SGD fits in the ``.fit`` text format of the BRDF benchmark bbm, model ``Bagher``.

bbm (https://github.com/bsdfbenchmark/bbm: ``docs/source/fitting.rst``, ``include/io/fit.h``)
stores one material per line, ``NAME = MODEL(...)``, and ``#`` starts a comment. Its
published SGD fits (``fits/bagher_sgd.fit``) are lines of the form (one line)::

    alum-bronze = Aggregate(Lambertian(albedo = [R, G, B]), Bagher(albedo = [...],
        alpha = [...], p = [...], eta = [[F0 R, G, B], [F1 R, G, B]], K = [...],
        Lambda = [...], c = [...], k = [...], theta0 = [...]))

with every list in the order red, green, blue. Each bbm parameter is one of ours,
unchanged (``include/bsdfmodel/bagher.h``, ``include/ndf/sgd.h``,
``include/bsdfmodel/lambertian.h``, ``include/bsdfmodel/microfacet.h``):

============================  =======================================================
bbm                           sgdstat
============================  =======================================================
``Lambertian(albedo)``        ``rho_d``: bbm's term is ``albedo / pi``, our ``rho_d / pi``
``Bagher(albedo)``            ``rho_s``: bbm scales ``D G F / (pi cos_i cos_o)`` by it
``alpha``, ``p``              ``alpha``, ``p``
``eta = [F0, F1]``            ``F0``, ``F1``: bbm's Fresnel is Schlick's with ``F0`` minus
                              ``F1 cos``, at ``cos = (i.h + o.h) / 2 = cos theta_d``
``K``                         :func:`~sgdstat.models.sgd.sgd_K` ``(alpha, p)``: bbm's D is
                              ``K exp(-t) t**-p / (pi cos**4)``, our ``sgd_D``
``Lambda, c, k, theta0``      ``lambda, c, k, theta0`` of the G1 approximation
                              (:mod:`sgdstat.models.g1_approx`); bbm's G is its product
                              over the two directions
============================  =======================================================

So a line needs no conversion; the one difference in the model is that bbm evaluates G1
with the approximation where sgdstat's fits use the exact SGD G1. bbm marks ``K`` and
the G1 parameters as dependent; ``K`` is computed here from ``alpha, p``. Numbers are written
as Python float literals (``repr``: the shortest text that reads back as the same
double, e.g. ``0.0478786``, ``1.0``, ``1.12717e-07``), the form of bbm's published file;
``significant=n`` rounds to ``n`` significant digits first (that file holds the paper's
six).
"""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping, Sequence

from sgdstat.data.reference import CHANNELS, SGD_PARAMS

__all__ = ["G1_PARAMS", "bagher_line", "parse_bagher_line", "bagher_inputs", "write_fit_file"]

G1_PARAMS = ("lambda", "c", "k", "theta0")
"""Parameters of the G1 approximation in a ``Bagher`` entry (theta0 in radians)."""

# bbm keyword of the Bagher entry -> our parameter name(s), in the order of bbm's file
_BAGHER_FIELDS = (
    ("albedo", "rho_s"),
    ("alpha", "alpha"),
    ("p", "p"),
    ("eta", ("F0", "F1")),
    ("K", "K"),
    ("Lambda", "lambda"),
    ("c", "c"),
    ("k", "k"),
    ("theta0", "theta0"),
)
_LINE = re.compile(
    r"^\s*(?P<name>[^=#]+?)\s*=\s*Aggregate\(\s*Lambertian\(\s*albedo\s*=\s*(?P<diffuse>\[[^\]]*\])"
    r"\s*\)\s*,\s*Bagher\((?P<args>.*)\)\s*\)\s*$"
)
_ARG = re.compile(r"(\w+)\s*=\s*(\[\[.*?\]\]|\[.*?\])")


def _number(x: float, significant: int | None) -> str:
    x = float(x)
    return repr(x if significant is None else float(f"{x:.{significant}g}"))


def _list(values, significant) -> str:
    return "[" + ", ".join(_number(v, significant) for v in values) + "]"


def bagher_line(name: str, params: Sequence[Mapping], g1: Sequence[Mapping], *,
                significant: int | None = None) -> str:
    """One bbm ``.fit`` line (without newline) for an SGD fit with its G1 approximation.

    Parameters
    ----------
    name : str
        Material name, the key of the line.
    params : sequence of 3 mappings
        SGD parameters ``rho_d, rho_s, alpha, p, F0, F1`` of the red, green and blue
        channel (dimensionless; ``rho`` as in :mod:`sgdstat.models.cook_torrance`).
    g1 : sequence of 3 mappings
        ``lambda, c, k, theta0`` (theta0 in radians) of the G1 approximation per channel;
        bbm uses ``theta0`` as given, which for a consistent line is
        :func:`~sgdstat.models.g1_approx.g1_theta0` ``(lambda, c, k)`` (as the G1 refit
        files store it; the published table rounds it).
    significant : int, optional
        Round every number to this many significant digits (default: full precision).

    Returns
    -------
    str
    """
    from sgdstat.models.sgd import sgd_K

    if len(params) != len(CHANNELS) or len(g1) != len(CHANNELS):
        raise ValueError(f"need one parameter set per channel {CHANNELS}")
    rows = [{**{k: float(p[k]) for k in SGD_PARAMS}, **{k: float(g[k]) for k in G1_PARAMS}}
            for p, g in zip(params, g1, strict=True)]
    for row in rows:
        row["K"] = float(sgd_K(row["alpha"], row["p"]))

    def field(key):
        if isinstance(key, tuple):
            return "[" + ", ".join(_list([r[k] for r in rows], significant) for k in key) + "]"
        return _list([r[key] for r in rows], significant)

    args = ", ".join(f"{bbm} = {field(ours)}" for bbm, ours in _BAGHER_FIELDS)
    return (f"{name} = Aggregate(Lambertian(albedo = {field('rho_d')}), "
            f"Bagher({args}))")


def parse_bagher_line(line: str) -> tuple[str, dict[str, list[float]]]:
    """Read a bbm ``Aggregate(Lambertian(...), Bagher(...))`` line.

    Parameters
    ----------
    line : str

    Returns
    -------
    name : str
    values : dict of str to list of 3 floats
        Our names (``rho_d, rho_s, alpha, p, F0, F1, K, lambda, c, k, theta0``), each
        red, green, blue.

    Raises
    ------
    ValueError
        If the line is not such an entry or a parameter is missing or not 3 numbers.
    """
    match = _LINE.match(line)
    if match is None:
        raise ValueError(f"not a bbm Aggregate(Lambertian, Bagher) line: {line[:60]!r}")
    raw = {"rho_d": ast.literal_eval(match["diffuse"])}
    found = dict(_ARG.findall(match["args"]))
    for bbm, ours in _BAGHER_FIELDS:
        if bbm not in found:
            raise ValueError(f"{match['name']}: Bagher entry has no {bbm}")
        value = ast.literal_eval(found[bbm])
        raw.update(zip(ours, value, strict=True) if isinstance(ours, tuple) else {ours: value})
    values = {}
    for key, value in raw.items():
        if len(value) != len(CHANNELS):
            raise ValueError(f"{match['name']}: {key} has {len(value)} value(s), expected 3")
        values[key] = [float(v) for v in value]
    return match["name"], values


def bagher_inputs(fit: Mapping, g1: Mapping[str, Mapping]) -> tuple[list[dict], list[dict]]:
    """The arguments ``params, g1`` of :func:`bagher_line` from workflow outputs.

    Parameters
    ----------
    fit : mapping
        An SGD fit file (``results/fits/sgd/<material>.json``): the maximum-likelihood
        ``params`` of every channel.
    g1 : mapping of channel name to mapping
        The G1 refit file of each channel (``results/g1/<material>/<channel>.json``): its
        ``point``, the approximation fitted at the maximum-likelihood ``(alpha, p)``.

    Raises
    ------
    ValueError
        If the fit is not an SGD fit or a channel is missing.
    """
    from sgdstat.results import FitFile

    if fit.get("model") != "sgd":
        raise ValueError(f"bbm's Bagher model needs an SGD fit, not {fit.get('model')!r}")
    missing = [c for c in CHANNELS if c not in fit.get("channels", {}) or c not in g1]
    if missing:
        raise ValueError(f"channels {missing} are missing from the fit or the G1 files")
    return ([FitFile.of(fit).params(c) for c in CHANNELS],
            [g1[c]["point"] for c in CHANNELS])


def write_fit_file(path, lines: Sequence[str], *, comment: str = "") -> None:
    """Write a bbm ``.fit`` file: ``# comment`` lines, then one line per material."""
    head = [f"# {text}" for text in comment.splitlines()]
    with open(path, "w") as fh:
        fh.write("\n".join([*head, *lines]) + "\n")
