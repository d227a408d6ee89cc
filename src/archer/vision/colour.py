"""Colour models: two Gaussian mixtures in YUV space, one for the face, one for the arrow tip.

After the real robot's detector [RAS13 §7.4]: "two separate GMM models are fitted
to represent the target's and arrow's color characteristics in YUV color space", and pixels are
filtered by their likelihood under each model. Not published, so ours: the face model is the
union of one small mixture per ring colour (each component keeps its colour, so the rings can be
told apart), the thresholds are low quantiles of the training pixels' own log-likelihoods, and
every pixel is classified through a lookup table over quantised YUV (6 bits per channel), which
makes a 640×480 frame cost two array look-ups instead of a GMM evaluation per pixel.

Labelled images (the input of :func:`calibrate`): a ``uint8`` label image beside each photo, one
label per pixel: 0 other, 1 gold, 2 red, 3 blue, 4 black, 5 white, 6 arrow tip, 255 unlabelled.
:func:`archer.vision.render.render` writes such labels for its images.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from archer._validation import Array, at_least
from archer.results.export import atomic_write
from archer.vision.errors import ImageError
from archer.vision.render import CLASS_NAMES, IGNORE, OTHER, RING_CLASSES, TIP

QUANT_BITS = 6


@dataclass(frozen=True, eq=False)  # array fields: compare by identity
class Mixture:
    """A Gaussian mixture in YUV (0–255 per channel).

    Attributes:
        weights: component weights, shape ``(K,)``, summing to 1.
        means: shape ``(K, 3)``.
        covariances: full covariances, shape ``(K, 3, 3)``.
        classes: the colour class of each component (1–5 rings, 6 tip), shape ``(K,)``.
    """

    weights: Array
    means: Array
    covariances: Array
    classes: NDArray[np.int64]

    def component_log_densities(self, yuv: Array) -> Array:
        """log(w_k N(x | μ_k, Σ_k)) for each point and component, shape ``(n, K)``."""
        chol = np.linalg.cholesky(self.covariances)  # (K, 3, 3)
        diff = yuv[:, None, :] - self.means[None]  # (n, K, 3)
        z = np.linalg.solve(chol[None], diff[..., None])[..., 0]
        log_det = 2 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        return np.log(self.weights) - 0.5 * ((z**2).sum(-1) + log_det + 3 * np.log(2 * np.pi))

    def to_dict(self) -> dict[str, Any]:
        """Plain lists, for JSON."""
        return {
            "weights": self.weights.tolist(),
            "means": self.means.tolist(),
            "covariances": self.covariances.tolist(),
            "classes": self.classes.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Mixture:
        """Inverse of :meth:`to_dict`."""
        return cls(
            weights=np.asarray(data["weights"], float),
            means=np.asarray(data["means"], float),
            covariances=np.asarray(data["covariances"], float),
            classes=np.asarray(data["classes"], np.int64),
        )


def logsumexp_rows(a: Array) -> Array:
    """log Σ_k exp(a_nk), stable."""
    top = a.max(axis=1)
    return top + np.log(np.exp(a - top[:, None]).sum(axis=1))


@dataclass(frozen=True, eq=False)
class ColourModel:
    """The face and tip mixtures with their log-likelihood thresholds.

    A pixel is *tip* if its tip log-likelihood passes ``tip_threshold`` and beats its face
    log-likelihood; otherwise a *ring colour* (that of its most likely face component) if its
    face log-likelihood passes ``face_threshold``; otherwise *other*. With a ``background``
    mixture (fitted on the pixels labelled *other*, [ours]) a pixel must also be more likely
    under the face or tip model than under the background's: a likelihood-ratio test that keeps
    a pale boss under warm light from passing for the white ring.
    """

    face: Mixture
    tip: Mixture
    face_threshold: float
    tip_threshold: float
    background: Mixture | None = None
    source: str = ""

    def classify_yuv(self, yuv: Array) -> NDArray[np.uint8]:
        """Class (0 other, 1–5 ring colours, 6 tip) of YUV points, shape ``(n, 3) -> (n,)``."""
        face = self.face.component_log_densities(yuv)
        tip_ll = logsumexp_rows(self.tip.component_log_densities(yuv))
        face_ll = logsumexp_rows(face)
        out = np.full(len(yuv), OTHER, np.uint8)
        ring = face_ll >= self.face_threshold
        tip = (tip_ll >= self.tip_threshold) & (tip_ll > face_ll)
        if self.background is not None:
            bg_ll = logsumexp_rows(self.background.component_log_densities(yuv))
            ring &= face_ll > bg_ll
            tip &= tip_ll > bg_ll
        out[ring] = self.face.classes[np.argmax(face[ring], axis=1)]
        out[tip] = TIP
        return out

    @cached_property
    def lookup_table(self) -> NDArray[np.uint8]:
        """Class of every quantised YUV colour, indexed by ``y<<12 | u<<6 | v`` (6-bit codes)."""
        levels = (np.arange(2**QUANT_BITS) + 0.5) * 2 ** (8 - QUANT_BITS)
        grid = np.stack(np.meshgrid(levels, levels, levels, indexing="ij"), -1).reshape(-1, 3)
        return np.concatenate(
            [self.classify_yuv(chunk) for chunk in np.array_split(grid, 16)]
        ).astype(np.uint8)

    def classify(self, bgr: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Class of every pixel of a BGR ``uint8`` image, shape ``(h, w)``."""
        yuv = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2YUV), np.uint8)
        shift = np.uint8(8 - QUANT_BITS)
        q = (yuv >> shift).astype(np.int32)
        index = (q[..., 0] << 2 * QUANT_BITS) | (q[..., 1] << QUANT_BITS) | q[..., 2]
        return self.lookup_table[index]

    def to_json(self) -> str:
        """The model as JSON text."""
        return json.dumps(
            {
                "format": "archer-colour-model-1",
                "source": self.source,
                "face_threshold": self.face_threshold,
                "tip_threshold": self.tip_threshold,
                "face": self.face.to_dict(),
                "tip": self.tip.to_dict(),
                "background": None if self.background is None else self.background.to_dict(),
            },
            indent=1,
        )

    @classmethod
    def from_json(cls, text: str) -> ColourModel:
        """Inverse of :meth:`to_json`; a bad file raises ``ValueError``."""
        try:
            data = json.loads(text)
            if data.get("format") != "archer-colour-model-1":
                raise ValueError(f"unknown format {data.get('format')!r}")
            return cls(
                face=Mixture.from_dict(data["face"]),
                tip=Mixture.from_dict(data["tip"]),
                background=Mixture.from_dict(data["background"])
                if data.get("background")
                else None,
                face_threshold=float(data["face_threshold"]),
                tip_threshold=float(data["tip_threshold"]),
                source=str(data.get("source", "")),
            )
        except (KeyError, TypeError, AttributeError, json.JSONDecodeError) as exc:
            raise ValueError(f"not an archer colour model: {exc}") from exc

    def save(self, path: str | Path) -> None:
        """Write the model to ``path`` as JSON (atomically: a crash leaves the old file)."""
        with atomic_write(path) as handle:
            handle.write(self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> ColourModel:
        """Read a model written by :meth:`save`."""
        try:
            return cls.from_json(Path(path).read_text())
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from exc


_DEFAULT: list[ColourModel] = []


def default_model() -> ColourModel:
    """The shipped model, fitted on rendered images (see its ``source``); loaded once."""
    if not _DEFAULT:
        from archer.vision._default_colours import MODEL_JSON

        _DEFAULT.append(ColourModel.from_json(MODEL_JSON))
    return _DEFAULT[0]


def image_pixels(
    image: NDArray[np.uint8], labels: NDArray[np.uint8], erode: int = 1, index: int = 0
) -> dict[int, Array]:
    """YUV pixels of each labelled class of one photo, away from the class boundaries by
    ``erode`` pixels; ``index`` names the photo in errors."""
    if image.ndim != 3 or image.shape[:2] != labels.shape:
        raise ImageError(
            f"image {index} has shape {image.shape} but its labels have shape {labels.shape}"
        )
    unknown = set(np.unique(labels).tolist()) - set(CLASS_NAMES) - {IGNORE}
    if unknown:
        raise ValueError(f"labels of image {index} hold unknown label values {sorted(unknown)}")
    yuv = cv2.cvtColor(image, cv2.COLOR_BGR2YUV).astype(float)
    kernel = np.ones((2 * erode + 1, 2 * erode + 1), np.uint8)
    found = {}
    for cls in CLASS_NAMES:
        mask = cv2.erode((labels == cls).astype(np.uint8), kernel) if erode else labels == cls
        if np.any(mask):
            found[cls] = yuv[mask.astype(bool)]
    return found


def training_pixels(
    images: Iterable[NDArray[np.uint8]],
    labels: Iterable[NDArray[np.uint8]],
    *,
    max_pixels: int = 4000,
    seed: int = 0,
    erode: int = 1,
    progress: Callable[[int], None] | None = None,
) -> dict[int, Array]:
    """A uniform sample of at most ``max_pixels`` YUV pixels of each labelled class, streamed.

    The photos are read one at a time (``images`` and ``labels`` may be generators), so memory
    does not grow with their number: every pixel gets a uniform random key and each class keeps
    the ``max_pixels`` pixels with the smallest keys (bottom-k sampling, a reservoir sample
    [Vitter 1985]). Seeded: the same photos in the same order give the same sample.
    ``progress(i)`` is called after photo i (1-based).
    """
    at_least(max_pixels, 10, "max_pixels")
    rng = np.random.default_rng(seed)
    kept: dict[int, tuple[Array, Array]] = {}  # class -> (keys, pixels)
    count = 0
    for count, (img, lab) in enumerate(zip(images, labels, strict=True), 1):
        for cls, x in image_pixels(img, lab, erode, count - 1).items():
            keys = rng.random(len(x))
            if cls in kept:
                keys, x = np.r_[kept[cls][0], keys], np.vstack([kept[cls][1], x])
            if len(keys) > max_pixels:
                top = np.argpartition(keys, max_pixels)[:max_pixels]
                keys, x = keys[top], x[top]
            kept[cls] = (keys, x)
        if progress is not None:
            progress(count)
    if count == 0:
        raise ValueError("need at least one labelled photo, got none")
    return {cls: x[np.argsort(keys)] for cls, (keys, x) in kept.items()}


def calibrate(
    images: Iterable[NDArray[np.uint8]],
    labels: Iterable[NDArray[np.uint8]],
    *,
    components_per_colour: int = 2,
    tip_components: int = 2,
    background_components: int = 4,
    max_pixels: int = 4000,
    quantile: float = 0.005,
    seed: int = 0,
    source: str = "",
) -> ColourModel:
    """Fit the face and tip mixtures from labelled example images (streamed, see
    :func:`training_pixels`); :func:`fit_model` documents the arguments."""
    pixels = training_pixels(images, labels, max_pixels=max_pixels, seed=seed)
    return fit_model(
        pixels,
        components_per_colour=components_per_colour,
        tip_components=tip_components,
        background_components=background_components,
        quantile=quantile,
        seed=seed,
        source=source,
    )


def fit_model(
    pixels: dict[int, Array],
    *,
    components_per_colour: int = 2,
    tip_components: int = 2,
    background_components: int = 4,
    quantile: float = 0.005,
    seed: int = 0,
    source: str = "",
) -> ColourModel:
    """Fit the face and tip mixtures to sampled pixels of each class.

    Args:
        pixels: YUV pixels per class (:func:`training_pixels`); every ring colour and the tip
            must be present.
        components_per_colour: mixture components per ring colour.
        tip_components: mixture components of the tip model.
        background_components: components of the background model, fitted on the pixels
            labelled *other*; 0 for none (the paper's two models alone).
        quantile: each threshold lets this fraction of its own training pixels fail [ours].
        seed: seed of the EM initialisation.
        source: a note stored in the model (where its data came from).

    Returns:
        The fitted :class:`ColourModel`.
    """
    from sklearn.mixture import GaussianMixture

    at_least(components_per_colour, 1, "components_per_colour")
    at_least(tip_components, 1, "tip_components")
    at_least(background_components, 0, "background_components")
    if not 0 < quantile < 0.5:
        raise ValueError(f"quantile must lie in (0, 0.5), got {quantile}")
    missing = [CLASS_NAMES[c] for c in (*RING_CLASSES, TIP) if len(pixels.get(c, ())) < 10]
    if missing:
        raise ValueError(f"the labels hold (almost) no pixels of: {', '.join(missing)}")

    def fit(x: Array, k: int, cls: int) -> Mixture:
        gmm = GaussianMixture(k, covariance_type="full", reg_covar=1.0, random_state=seed).fit(x)
        return Mixture(gmm.weights_, gmm.means_, gmm.covariances_, np.full(k, cls, np.int64))

    parts = [fit(pixels[c], components_per_colour, c) for c in RING_CLASSES]
    counts = np.array([len(pixels[c]) for c in RING_CLASSES], float)
    face = Mixture(
        weights=np.concatenate([p.weights * n for p, n in zip(parts, counts, strict=True)])
        / counts.sum(),
        means=np.concatenate([p.means for p in parts]),
        covariances=np.concatenate([p.covariances for p in parts]),
        classes=np.concatenate([p.classes for p in parts]),
    )
    tip = fit(pixels[TIP], tip_components, TIP)
    background = None
    if background_components:
        if len(pixels.get(OTHER, ())) < 10:
            raise ValueError("the labels hold (almost) no pixels of: other (the background)")
        background = fit(pixels[OTHER], background_components, OTHER)
    face_px = np.concatenate([pixels[c] for c in RING_CLASSES])
    face_ll = logsumexp_rows(face.component_log_densities(face_px))
    tip_ll = logsumexp_rows(tip.component_log_densities(pixels[TIP]))
    return ColourModel(
        face=face,
        tip=tip,
        face_threshold=float(np.quantile(face_ll, quantile)),
        tip_threshold=float(np.quantile(tip_ll, quantile)),
        background=background,
        source=source,
    )


def confusion(model: ColourModel, pixels: dict[int, Array]) -> dict[str, dict[str, float]]:
    """For each labelled class, the fraction of its pixels the model puts in each class."""
    out: dict[str, dict[str, float]] = {}
    for cls, x in sorted(pixels.items()):
        got = model.classify_yuv(x)
        out[CLASS_NAMES[cls]] = {
            CLASS_NAMES[k]: float(np.mean(got == k)) for k in CLASS_NAMES if np.any(got == k)
        }
    return out


def label_path(image_path: str | Path) -> Path:
    """Where the labels of a photo live: ``NAME.labels.png`` beside ``NAME.jpg``."""
    path = Path(image_path)
    return path.with_name(path.stem + ".labels.png")


def read_labels(path: str | Path, shape: tuple[int, int]) -> NDArray[np.uint8]:
    """Read a label image (8-bit, one channel) that must have the photo's ``shape`` (h, w)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no label image {path} (labels go in NAME.labels.png)")
    labels = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if labels is None or labels.ndim != 2 or labels.dtype != np.uint8:
        raise ImageError(f"{path} is not an 8-bit one-channel label image")
    if labels.shape != shape:
        raise ImageError(f"{path} has shape {labels.shape}, its photo has {shape}")
    return np.asarray(labels, np.uint8)
