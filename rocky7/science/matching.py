"""Automatic matching of a measured spectrum against the spectral library (section 5, Fig. 11).

Scores are angles in radians, **lower is better**, and independent of the spectrum's overall scale
(the calibrated reflectance is only "apparent": the target's tilt scales it):

* ``"sam"`` -- the spectral angle between the measured and the library spectrum;
* ``"correlation"`` -- the angle arccos(r) of the Pearson correlation r (the spectral angle after
  removing each spectrum's mean: also blind to an additive offset);
* ``"sam+dust"`` (default) -- the spectral angle between the measurement and its best non-negative fit
  a * R_material + b * R_soil: a dust-coated rock ((1 - f) rock + f soil, the spectrometer model's
  mixing) is matched to the rock underneath, and f = b / (a + b) is estimated.

Confidence is the posterior probability of the best material under Gaussian band noise,
p_i ~ exp(-(score_i^2 - best^2) / (2 tau^2)), uniform prior, with the noise level tau estimated from
the best fit's own residual (see :meth:`Matcher.confidences`) unless ``angle_scale`` fixes it.  The
margin (second-best score minus best) is reported too.
Everything works on (n, n_bands) arrays at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from typing import TYPE_CHECKING

from rocky7.science.library import SpectralLibrary

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

METHODS = ("sam", "correlation", "sam+dust")
MIN_ANGLE_SCALE = math.radians(0.01)  # [rad] floor of the estimated tau (project choice)
MAX_DUST = 0.8  # largest dust fraction the "sam+dust" fit may explain (project choice): under more, it is soil


@dataclass(frozen=True)
class Match:
    name: str  # best library material
    score: float  # [rad] its score (lower is better)
    confidence: float  # posterior probability of ``name`` in [0, 1]
    margin: float  # [rad] second-best score minus best
    ranked: tuple[tuple[str, float], ...]  # (name, score) best first
    dust_fraction: float | None = None  # estimated f (method "sam+dust" only)


def _normalise(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    return x / np.where(n > 0, n, 1.0)


def _angle(cos: np.ndarray) -> np.ndarray:
    return np.arccos(np.clip(cos, -1.0, 1.0))


class Matcher:
    """Matches spectra against ``library`` (optionally a subset of its materials)."""

    def __init__(self, library: SpectralLibrary, method: str = "sam+dust", angle_scale: float | None = None,
                 materials: tuple[str, ...] | None = None) -> None:
        if method not in METHODS:
            raise ValueError(f"unknown matching method {method!r}; use one of {METHODS}")
        self.library = library
        self.method = method
        self.angle_scale = angle_scale
        self.names = tuple(materials) if materials is not None else library.names
        self.refs = np.vstack([library.spectrum(n) for n in self.names])  # (k, b)
        self.soil = library.spectrum("soil")

    # ---- scores --------------------------------------------------------------------------------
    def scores(self, spectra: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Scores (n, k) [rad] of spectra (n, b) against every material; and dust fractions (n, k) or None."""
        m = np.atleast_2d(np.asarray(spectra, dtype=float))
        if m.shape[-1] != self.refs.shape[1]:
            raise ValueError(f"spectra have {m.shape[-1]} bands, the library {self.refs.shape[1]}")
        if self.method == "sam":
            return _angle(_normalise(m) @ _normalise(self.refs).T), None
        if self.method == "correlation":
            mc = m - m.mean(axis=1, keepdims=True)
            rc = self.refs - self.refs.mean(axis=1, keepdims=True)
            return _angle(_normalise(mc) @ _normalise(rc).T), None
        return self._dust_scores(m)

    def _dust_scores(self, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Best fit m ~ a r + b s with a, b >= 0 and dust fraction f = b / (a + b) <= MAX_DUST, for every
        (spectrum, material), in closed form.  Candidates: the free least-squares fit when it is feasible,
        and the two boundary fits f = 0 (r alone) and f = MAX_DUST (one fixed mixture).  Soil itself is
        matched alone.  Without the bound, "soil under 100 % dust" would tie every rock with soil."""
        r, s = self.refs, self.soil  # (k, b), (b,)
        mm = np.einsum("nb,nb->n", m, m)[:, None]  # (n, 1)

        def single(vec: np.ndarray) -> np.ndarray:  # |fit|^2 of the best a >= 0 fit of m ~ a vec, (n, k)
            proj = m @ vec.T
            return np.maximum(proj, 0.0) ** 2 / np.einsum("kb,kb->k", vec, vec)

        rr = np.einsum("kb,kb->k", r, r)
        ss = float(s @ s)
        rs = r @ s
        mr = m @ r.T  # (n, k)
        ms = (m @ s)[:, None]  # (n, 1)
        det = rr * ss - rs ** 2  # (k,), 0 for soil itself
        ok_det = det > 1e-9 * rr * ss
        safe = np.where(ok_det, det, 1.0)
        a = (mr * ss - ms * rs) / safe
        b = (ms * rr - mr * rs) / safe
        with np.errstate(invalid="ignore", divide="ignore"):
            f_free = np.where(a + b > 0, b / (a + b), 0.0)
        free_ok = ok_det & (a >= 0) & (b >= 0) & (f_free <= MAX_DUST)
        fit_free = np.where(free_ok, a * mr + b * ms, -1.0)  # |fit|^2 = fit . m at the LS solution
        fit_clean = single(r)
        mixed = (1.0 - MAX_DUST) * r + MAX_DUST * s
        fit_mixed = np.where(ok_det, single(mixed), -1.0)
        stack = np.stack([fit_free, fit_clean, fit_mixed])  # (3, n, k)
        pick = np.argmax(stack, axis=0)
        fit2 = np.take_along_axis(stack, pick[None], axis=0)[0]
        f = np.choose(pick, [f_free, np.zeros_like(f_free), np.full_like(f_free, MAX_DUST)])
        cos = np.sqrt(np.clip(fit2, 0.0, None) / np.where(mm > 0, mm, 1.0))
        return _angle(cos), np.where(ok_det, f, 0.0)

    # ---- decisions ---------------------------------------------------------------------------------
    def confidences(self, scores: np.ndarray) -> np.ndarray:
        """Posterior probabilities (n, k) from scores (n, k).

        p_i ~ exp(-(score_i^2 - best^2) / (2 tau^2)).  For a least-squares fit, score^2 ~ |residual|^2 /
        |m|^2, so this is the likelihood ratio of Gaussian band noise of relative size tau.  With
        ``angle_scale=None`` tau is estimated from the best fit itself, tau^2 = best^2 / (n_bands - 2)
        (the residual of the right material is noise alone), floored at MIN_ANGLE_SCALE: an unknown
        material, fitting nothing well, then gets a low confidence.
        """
        best = scores.min(axis=1, keepdims=True)
        if self.angle_scale is None:
            tau2 = np.maximum(best ** 2 / (self.refs.shape[1] - 2), MIN_ANGLE_SCALE ** 2)
        else:
            tau2 = self.angle_scale ** 2
        p = np.exp(-(scores ** 2 - best ** 2) / (2.0 * tau2))
        return p / p.sum(axis=1, keepdims=True)

    def identify(self, spectra: np.ndarray) -> np.ndarray:
        """Index (n,) into ``names`` of the best material for each spectrum (n, b)."""
        sc, _ = self.scores(spectra)
        return np.argmin(sc, axis=1)

    def match(self, spectrum: np.ndarray) -> Match:
        """Best material, score, confidence, margin and the ranked list for one spectrum (b,)."""
        sc, f = self.scores(np.asarray(spectrum, dtype=float)[None, :])
        order = np.argsort(sc[0], kind="stable")
        best = int(order[0])
        conf = self.confidences(sc)[0, best]
        margin = float(sc[0, order[1]] - sc[0, best]) if order.size > 1 else math.inf
        return Match(name=self.names[best], score=float(sc[0, best]), confidence=float(conf), margin=margin,
                     ranked=tuple((self.names[i], float(sc[0, i])) for i in order),
                     dust_fraction=None if f is None else float(f[0, best]))


def confusion_table(true_names: list[str] | np.ndarray, predicted_names: list[str] | np.ndarray,
                    labels: tuple[str, ...]) -> "pd.DataFrame":
    """pandas DataFrame of counts: rows the true material, columns the identified one (all ``labels``)."""
    import pandas as pd

    t = pd.Categorical(np.asarray(true_names), categories=list(labels))
    p = pd.Categorical(np.asarray(predicted_names), categories=list(labels))
    table = pd.crosstab(t, p, dropna=False).reindex(index=list(labels), columns=list(labels), fill_value=0)
    table.index.name, table.columns.name = "true", "identified"
    return table.astype(int)


def accuracy_by_material(table: "pd.DataFrame") -> "pd.Series":
    """pandas Series: fraction identified correctly per true material (diagonal / row sum)."""
    diag = np.diag(table.to_numpy())
    return (table.assign(_d=diag)["_d"] / table.sum(axis=1)).rename("accuracy")
