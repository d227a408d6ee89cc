"""``archer vision ...``: render labelled test photos, calibrate the colour models, detect a hit,
and run a whole learning session whose every feedback comes from a photo.

OpenCV is imported only when a command runs, so ``archer`` works without the ``vision`` extra.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from archer.learners.registry import learner_names
from archer.results.export import atomic_write, atomic_write_bytes

app = typer.Typer(
    help="Feedback from a camera: find the face and the arrow in a photo.",
    no_args_is_help=True,
)


def register(root: typer.Typer) -> None:
    """Add ``archer vision`` to the root app."""
    root.add_typer(app, name="vision")


@app.callback()
def _need_vision() -> None:
    """Feedback from a camera: find the face and the arrow in a photo."""
    try:
        import archer.vision  # noqa: F401
    except ImportError as exc:  # one line, exit code 1, no traceback
        typer.echo(f"archer: error: {exc}", err=True)
        raise typer.Exit(1) from None


@app.command("render")
def render_cmd(
    out_dir: Annotated[Path, typer.Argument(help="Folder for the photos, labels and truth.")],
    count: Annotated[int, typer.Option(help="How many photos.")] = 4,
    seed: int = typer.Option(0, help="Root seed; photo i uses SeedSequence(seed, spawn_key=(i,))."),
    set_name: Annotated[
        str | None,
        typer.Option(
            "--set", help="A named set: clean, typical, hard, real_arrow (default: the demo's)."
        ),
    ] = None,
) -> None:
    """Write random labelled photos: NAME.jpg, NAME.labels.png (for calibrate), NAME.json
    (truth), and NAME.previous.jpg where a set's photo has an older arrow in it."""

    from archer._validation import at_least
    from archer.vision.colour import label_path
    from archer.vision.scenes import make_set, random_rendering

    at_least(count, 1, "count")
    out_dir.mkdir(parents=True, exist_ok=True)
    samples = make_set(set_name, count, seed) if set_name is not None else None
    for i in range(count):
        if samples is None:
            shot, previous, face = (
                random_rendering(np.random.SeedSequence(seed, spawn_key=(i,))),
                None,
                0.5,
            )
        else:
            shot, previous, face = (
                samples[i].rendering,
                samples[i].previous,
                samples[i].face_diameter,
            )
        image = out_dir / f"shot_{i + 1:03d}.jpg"
        _write_image(image, shot.image)
        _write_image(label_path(image), shot.labels)
        if previous is not None:
            _write_image(image.with_suffix(".previous.jpg"), previous)
        truth = {
            "hits": shot.hits.tolist(),
            "face_diameter": face,
            "centre_px": shot.centre_px.tolist(),
            "tips_px": shot.tips_px.tolist(),
            "plane_to_image": shot.plane_to_image.tolist(),
        }
        with atomic_write(image.with_suffix(".json")) as handle:
            handle.write(json.dumps(truth, indent=1))
        lat, ver = shot.hits[-1]
        typer.echo(f"{image}  true hit ({lat:+.4f}, {ver:+.4f}) m, face {face} m")


@app.command("calibrate")
def calibrate_cmd(
    images: Annotated[
        list[Path], typer.Argument(help="Photos, each with NAME.labels.png beside it.")
    ],
    out: Annotated[Path, typer.Option(help="Where to write the colour models.")] = Path(
        "colours.json"
    ),
    components: Annotated[int, typer.Option(help="Mixture components per ring colour.")] = 2,
    seed: Annotated[int, typer.Option(help="Seed of the pixel sample and of EM.")] = 0,
    max_pixels: Annotated[
        int, typer.Option(help="Pixels kept per labelled class, at most (a uniform sample).")
    ] = 4000,
) -> None:
    """Fit the face and tip colour models (YUV GMMs) from labelled photos, for a face or tip
    that is not standard (a standard face needs no calibration).

    Labels: NAME.labels.png beside each NAME.jpg, one 8-bit value per pixel: 0 other, 1 gold,
    2 red, 3 blue, 4 black, 5 white, 6 arrow tip, 255 unlabelled (``archer vision render``
    writes such files). The photos are read one at a time: memory does not grow with their
    number.
    """
    from rich.progress import Progress

    from archer.vision.colour import (
        CLASS_NAMES,
        confusion,
        fit_model,
        label_path,
        read_labels,
        training_pixels,
    )
    from archer.vision.detect import read_image

    photos = (read_image(p) for p in images)
    shapes: list[tuple[int, int]] = []

    def labels() -> Iterator[np.ndarray]:
        for path, shape in zip(images, shapes, strict=False):
            yield read_labels(label_path(path), shape)

    def photos_noting_shape() -> Iterator[np.ndarray]:
        for photo in photos:
            shapes.append(photo.shape[:2])
            yield photo

    with Progress(transient=True) as bar:
        task = bar.add_task("sampling labelled pixels", total=len(images))
        pixels = training_pixels(
            photos_noting_shape(),
            labels(),
            max_pixels=max_pixels,
            seed=seed,
            progress=lambda i: bar.update(task, completed=i),
        )
        bar.add_task("fitting the mixtures", total=None)
        source = (
            f"archer vision calibrate on {len(images)} photo(s): "
            + " ".join(p.name for p in images[:20])
            + (" …" if len(images) > 20 else "")
        )
        model = fit_model(pixels, components_per_colour=components, seed=seed, source=source)
    model.save(out)
    table = confusion(model, pixels)
    typer.echo(f"wrote {out}; sampled labelled pixels classified as their own label:")
    for name in CLASS_NAMES.values():
        if name in table:
            typer.echo(f"  {name:6s} {100 * table[name].get(name, 0.0):6.2f} %")


@app.command("detect")
def detect_cmd(
    image: Annotated[Path, typer.Argument(help="A colour photo of the face with one arrow.")],
    show: Annotated[
        Path | None, typer.Option(help="Save the photo with the detection drawn on it.")
    ] = None,
    model: Annotated[
        Path | None,
        typer.Option(help="Colour models from calibrate (default: adapted to the photo)."),
    ] = None,
    face_diameter: Annotated[
        float, typer.Option(help="Face diameter, metres (the scale of the hit).")
    ] = 0.5,
    tip_diameter: Annotated[
        float, typer.Option(help="Diameter of the coloured arrow tip, metres.")
    ] = 0.03,
    max_radius: Annotated[
        float | None,
        typer.Option(
            help="Accept hits up to this far from the centre, metres (default: the face)."
        ),
    ] = None,
    roll: Annotated[
        float | None,
        typer.Option(
            help="The camera's roll, degrees, if known (default: measured, or assumed level)."
        ),
    ] = None,
    previous: Annotated[
        Path | None,
        typer.Option(help="The photo before this arrow was shot: report only the new arrow."),
    ] = None,
) -> None:
    """Print the hit (lateral, vertical) in metres; +lateral is the archer's left, + is up.

    Exit code 0: a reliable hit; 2: a hit with low confidence (printed, flagged); 1: an error
    (no face, no arrow, several arrows, arrow off the face, unreadable file).
    """

    from archer.vision.annotate import annotate
    from archer.vision.colour import ColourModel
    from archer.vision.detect import DetectorConfig, detect, read_image

    config = DetectorConfig(
        face_diameter=face_diameter,
        tip_diameter=tip_diameter,
        max_radius=max_radius,
        roll_deg=roll,
    )
    photo = read_image(image)
    before = read_image(previous) if previous is not None else None
    found = detect(photo, ColourModel.load(model) if model else None, config, previous=before)
    lat, ver = found.hit
    typer.echo(
        f"hit: lateral {lat:+.4f} m, vertical {ver:+.4f} m (distance {found.distance:.4f} m), "
        f"confidence {found.confidence:.2f}; orientation: {found.orientation}"
    )
    for note in found.notes:
        typer.echo(f"  note: {note}")
    if show is not None:
        _write_image(show, annotate(photo, found, config))
        typer.echo(f"wrote {show}")
    if not found.reliable:
        typer.echo(
            f"archer: warning: low confidence ({found.confidence:.2f} < {config.low_confidence})",
            err=True,
        )
        raise typer.Exit(2)


@app.command("demo")
def demo_cmd(
    trials: Annotated[
        int, typer.Option(help="Shots to fire (shots without a measurement count).")
    ] = 30,
    seed: Annotated[int, typer.Option(help="Seed of the learner and of the photos.")] = 0,
    learner: Annotated[
        str,
        typer.Option(help="A learner of the registry: " + ", ".join(learner_names()) + "."),
    ] = "robust_archer",
    stop_within: Annotated[
        float, typer.Option(help="Stop at the first measured hit this close, m.")
    ] = 0.05,
    save_dir: Annotated[Path | None, typer.Option(help="Write every photo there.")] = None,
    model: Annotated[
        Path | None,
        typer.Option(help="Colour models from calibrate (default: adapted to each photo)."),
    ] = None,
) -> None:
    """A whole learning session where every feedback is measured in a rendered photo."""
    from archer import ArcheryTask
    from archer.learners.registry import make_learner
    from archer.runs.camera import run_camera_session
    from archer.vision.colour import ColourModel

    task = ArcheryTask()
    result = run_camera_session(
        task,
        make_learner(learner, task.theta0, seed=seed),
        trials=trials,
        stop_within=stop_within,
        model=ColourModel.load(model) if model else None,
        seed=np.random.SeedSequence(seed, spawn_key=(1,)),
        image_dir=save_dir,
    )
    typer.echo(f"{'shot':>4}  {'true hit (m)':>18}  {'measured (m)':>18}  {'conf':>4}  note")
    for k, shot in enumerate(result.trials, 1):
        true = "never arrived" if shot.true_hit is None else _pair(shot.true_hit)
        seen = "-" if shot.detected is None else _pair(shot.detected)
        conf = "-" if shot.confidence is None else f"{shot.confidence:.2f}"
        note = f"failed: {shot.failure}" if shot.failure else "told"
        typer.echo(f"{k:>4}  {true:>18}  {seen:>18}  {conf:>4}  {note}")
    first = result.first_hit(stop_within)
    errors = result.measurement_errors
    typer.echo(
        f"stopped: {result.stop_reason} after {result.n_trials} shots; first true hit within "
        f"{stop_within} m: {first if first else 'none'}; measurement error median "
        f"{1000 * np.median(errors):.1f} mm over {errors.size} told shots"
        if errors.size
        else f"stopped: {result.stop_reason} after {result.n_trials} shots; nothing measured"
    )


def _pair(v: np.ndarray) -> str:
    return f"({v[0]:+.3f}, {v[1]:+.3f})"


def _write_image(path: Path, image: np.ndarray) -> None:
    """Encode ``image`` by the suffix of ``path`` (JPEG at quality 100) and write it through the
    atomic writer; a suffix OpenCV cannot encode is an error naming the file."""
    import cv2

    try:
        ok, data = cv2.imencode(path.suffix or ".png", image, [cv2.IMWRITE_JPEG_QUALITY, 100])
    except cv2.error as exc:
        raise OSError(f"cannot write {str(path)!r}: OpenCV cannot encode {path.suffix!r}") from exc
    if not ok:
        raise OSError(f"cannot write {str(path)!r}: OpenCV cannot encode {path.suffix!r}")
    atomic_write_bytes(path, data.tobytes())
