"""Side-by-side animations of several policies on one scenario (MP4 and animated GIF).

Each panel is drawn by the env's own renderer (:class:`two_link_env.rendering.ArmRenderer` in
``rgb_array`` mode, the drawing ``env.render()`` returns): the arm in blue, the reference pose in
grey, the applied torques as arcs at the joints (red positive, green negative). A title row
names the scenario, the torque of a full arc and the simulated time; each panel is headed by its
policy's name::

    from agents.eval.compare import run_compare
    from agents.eval.video import write_video
    from two_link_env.scenarios import get_scenario

    results = run_compare(["pid", "smc"], [get_scenario("thesis-nominal")])
    write_video(results, "thesis_move")  # thesis_move.mp4 and thesis_move.gif

Only episode 0 of each result is shown. The clip plays in real time: frame ``f`` shows the
trajectory row at or before ``f / fps`` seconds. An episode that diverged keeps its last pose,
and its heading says when it diverged. Every panel draws torques on one scale (by default the
smallest torque limit among the results), so equal torques draw equal arcs.

Needs the ``video`` extra (pygame draws, the ffmpeg binary of ``imageio-ffmpeg`` encodes the MP4,
Pillow writes the GIF and the text); they are imported when a clip is made, not with this module.
"""

from __future__ import annotations

import importlib
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from agents.eval.results import EvalResult, Trajectory
from two_link_env.rendering import ArmRenderer

VIDEO_FORMATS: Final = ("mp4", "gif")
"""The formats :func:`write_video` writes (also the file suffixes)."""

MAX_FPS: Final = 50
"""Highest frame rate: GIF delays are whole hundredths of a second, and browsers play delays
below 20 ms at 100 ms."""

MIN_PANEL_WIDTH: Final = 96
"""Narrowest panel (px) whose labels stay legible."""

GIF_COLORS: Final = 64
"""Size of the one palette every GIF frame shares."""

GIF_EXACT_COLORS: Final = 16
"""How many of the palette's colours are the clip's most frequent colours, kept exactly."""

MP4_QUALITY: Final = 7
"""imageio-ffmpeg's quality (0-10) of the H.264 stream."""

MACRO_BLOCK: Final = 16
"""H.264 encodes 16x16 blocks: frames are padded to a multiple of it."""

INSTALL_HINT: Final = 'pip install "two-link-arm[video]"'

_WHITE: Final = (255, 255, 255)
_TEXT: Final = (20, 20, 20)
_NOTE: Final = (110, 110, 110)
_DIVERGED: Final = (190, 30, 30)
_RULE: Final = (200, 200, 200)


def _require(module: str) -> Any:
    """Import one dependency of the ``video`` extra, or raise a one-line ``ImportError``."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(
            f"writing a video needs {module.split('.')[0]}; install it with {INSTALL_HINT}"
        ) from exc


@dataclass(frozen=True)
class _Panel:
    """One policy's episode 0, as the clip shows it."""

    name: str
    trajectory: Trajectory


@dataclass(frozen=True)
class _ClipSpec:
    """A validated clip: what :func:`write_video` and :func:`render_frames` draw."""

    scenario: str
    panels: tuple[_Panel, ...]
    torque_scale: tuple[float, float]
    fps: int
    n_frames: int
    panel_width: int


def _check_int(name: str, value: object, low: int, high: int | None = None) -> int:
    """``value`` as an int in ``[low, high]``, or a ``TypeError``/``ValueError`` naming it."""
    want = f"an int >= {low}" if high is None else f"an int in [{low}, {high}]"
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be {want}, got {value!r}")
    if value < low or (high is not None and value > high):
        raise ValueError(f"{name} must be {want}, got {value}")
    return int(value)


def _check_positive(name: str, value: object) -> float:
    """``value`` as a finite float > 0, or a ``TypeError``/``ValueError`` naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a finite number > 0, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value}")
    return float(value)


def _clip_spec(
    results: object,
    fps: object,
    max_seconds: object,
    panel_width: object,
    torque_scale: object,
) -> _ClipSpec:
    """Validate the arguments of :func:`write_video` / :func:`render_frames`."""
    if isinstance(results, Mapping):
        results = list(results.values())
    if isinstance(results, (str, bytes)) or not isinstance(results, Iterable):
        raise TypeError(f"results must be a sequence of EvalResult, got {type(results).__name__}")
    results = list(results)
    if not results:
        raise ValueError("results must hold at least one EvalResult, got none")
    panels = []
    for i, r in enumerate(results):
        if not isinstance(r, EvalResult):
            raise TypeError(f"results[{i}] must be an EvalResult, got {type(r).__name__}")
        try:
            trajectory = r.trajectory(0)
        except KeyError:
            raise ValueError(
                f"results[{i}] ({r.policy!r} on {r.scenario.name!r}) has no trajectory of "
                "episode 0; evaluate with trajectories='first' or 'all'"
            ) from None
        if trajectory.t.size == 0:
            raise ValueError(f"results[{i}] ({r.policy!r}): episode 0 has no steps")
        panels.append(_Panel(r.policy, trajectory))
    if len({r.scenario.name for r in results}) > 1:
        listed = ", ".join(f"{r.policy!r} on {r.scenario.name!r}" for r in results)
        raise ValueError(f"results must all be of one scenario, got {listed}")

    fps = _check_int("fps", fps, 1, MAX_FPS)
    end = max(float(p.trajectory.t[-1]) for p in panels)
    if max_seconds is not None:
        end = min(end, _check_positive("max_seconds", max_seconds))
    panel_width = _check_int("panel_width", panel_width, MIN_PANEL_WIDTH)
    if torque_scale is None:
        limits = np.array([r.max_torque for r in results], dtype=np.float64).min(axis=0)
        scale = (float(limits[0]), float(limits[1]))
    elif isinstance(torque_scale, Sequence) and not isinstance(torque_scale, str):
        if len(torque_scale) != 2:
            raise ValueError(
                f"torque_scale must be None, a number or a pair, got {len(torque_scale)} values"
            )
        scale = (
            _check_positive("torque_scale[0]", torque_scale[0]),
            _check_positive("torque_scale[1]", torque_scale[1]),
        )
    else:
        value = _check_positive("torque_scale", torque_scale)
        scale = (value, value)
    return _ClipSpec(
        scenario=results[0].scenario.name,
        panels=tuple(panels),
        torque_scale=scale,
        fps=fps,
        n_frames=math.floor(end * fps + 1e-9) + 1,  # the last frame: the last row before `end`
        panel_width=panel_width,
    )


def _round_up(n: int) -> int:
    return -(-n // MACRO_BLOCK) * MACRO_BLOCK


def _fit(draw: Any, text: str, font: Any, room: float) -> str:
    """``text``, cut short with an ellipsis if it is wider than ``room`` pixels."""
    if draw.textlength(text, font=font) <= room:
        return text
    while len(text) > 1 and draw.textlength(text + "…", font=font) > room:
        text = text[:-1]
    return text + "…"


def _torque_note(scale: tuple[float, float]) -> str:
    amount = f"{scale[0]:g}" if scale[0] == scale[1] else f"{scale[0]:g} / {scale[1]:g}"
    return f"full arc = {amount} N·m"


class _Clip:
    """Renders the frames of a clip: the title row, then the panels side by side."""

    def __init__(self, spec: _ClipSpec) -> None:
        self._image = _require("PIL.Image")
        self._draw = _require("PIL.ImageDraw")
        fonts = _require("PIL.ImageFont")
        _require("pygame")

        self.spec = spec
        width = spec.panel_width
        self._title_font = fonts.load_default(size=max(12, round(0.075 * width)))
        self._label_font = fonts.load_default(size=max(11, round(0.07 * width)))
        self._title_h = round(1.7 * self._title_font.size)
        self._label_h = round(1.6 * self._label_font.size)
        self.size = (
            _round_up(width * len(spec.panels)),
            _round_up(self._title_h + self._label_h + width),
        )
        self._renderer = ArmRenderer("rgb_array", fps=spec.fps)

    def close(self) -> None:
        """Release the renderer."""
        self._renderer.close()

    def frame(self, f: int) -> Any:
        """Frame ``f`` (simulated time ``f / fps``) as an RGB ``PIL.Image``."""
        spec, width = self.spec, self.spec.panel_width
        t = f / spec.fps
        image = self._image.new("RGB", self.size, _WHITE)
        draw = self._draw.Draw(image)
        pad = round(0.3 * self._title_font.size)
        mid = self._title_h // 2
        font = self._title_font
        stamp = f"t = {t:.2f} s"
        draw.text((pad, mid), spec.scenario, fill=_TEXT, font=font, anchor="lm")
        draw.text((self.size[0] - pad, mid), stamp, fill=_TEXT, font=font, anchor="rm")
        note = _torque_note(spec.torque_scale)
        room = self.size[0] - 4 * pad - draw.textlength(spec.scenario + stamp, font=font)
        if draw.textlength(note, font=font) * 1.2 < room:  # left out when the row is too narrow
            draw.text((self.size[0] // 2, mid), note, fill=_NOTE, font=font, anchor="mm")
        draw.line([(0, self._title_h - 1), (self.size[0], self._title_h - 1)], fill=_RULE)
        for i, panel in enumerate(spec.panels):
            left, tr = i * width, panel.trajectory
            k = max(0, int(np.searchsorted(tr.t, t + 1e-9, side="right")) - 1)
            rgb = self._renderer.draw(
                q=tr.q[k],
                qd=tr.qd[k],
                tau=tr.tau[k],
                max_torque=spec.torque_scale,
                params=tr.params,
                t=float(tr.t[k]),
            )
            arm = self._image.fromarray(rgb).resize((width, width), self._image.Resampling.LANCZOS)
            image.paste(arm, (left, self._title_h + self._label_h))
            label, colour = _fit(draw, panel.name, self._label_font, width - 2 * pad), _TEXT
            if tr.diverged and t > tr.t[-1]:
                label = self._diverged_label(draw, panel.name, float(tr.t[-1]), width - 2 * pad)
                colour = _DIVERGED
            centre = (left + width // 2, self._title_h + self._label_h // 2)
            draw.text(centre, label, fill=colour, font=self._label_font, anchor="mm")
            if i:
                draw.line([(left, self._title_h), (left, self.size[1])], fill=_RULE)
        return image

    def _diverged_label(self, draw: Any, name: str, when: float, room: float) -> str:
        """``"<name>: diverged at <when> s"``, shortened (the name first) to fit ``room``."""
        font = self._label_font
        for suffix in (f": diverged at {when:.2f} s", ": diverged"):
            left = room - draw.textlength(suffix, font=font)
            if draw.textlength(name[:3] + "…", font=font) <= left:
                return _fit(draw, name, font, left) + suffix
        return _fit(draw, "diverged", font, room)

    def palette(self) -> NDArray[np.uint8]:
        """One GIF palette for the whole clip (``(n, 3)`` colours), from a few frames.

        The most frequent colours (the background, the drawing's and the text's own colours)
        are kept exactly; the rest of the palette is a median cut of the other colours with each
        distinct colour counted once, so that the small red and green arcs and the anti-aliased
        edges keep their hues.
        """
        picks = sorted({round(x) for x in np.linspace(0, self.spec.n_frames - 1, 6)})
        keys = np.concatenate([_colour_keys(self.frame(f)).ravel() for f in picks])
        distinct, counts = np.unique(keys, return_counts=True)
        order = np.argsort(counts, kind="stable")[::-1]
        colours = _key_colours(distinct[order])
        exact, rest = colours[:GIF_EXACT_COLORS], colours[GIF_EXACT_COLORS:]
        if not rest.size:
            return exact
        n = min(len(rest), GIF_COLORS - len(exact))
        swatch = self._image.fromarray(rest[np.newaxis])
        cut = swatch.quantize(colors=n, method=self._image.Quantize.MEDIANCUT)
        approx = np.array(cut.getpalette()[: 3 * n], dtype=np.uint8).reshape(-1, 3)
        return np.concatenate([exact, approx])


def _colour_keys(image: Any) -> NDArray[np.int32]:
    """Each pixel's colour as one int ``0xRRGGBB``."""
    rgb = np.asarray(image).astype(np.int32)
    return (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]


def _key_colours(keys: NDArray[np.int32]) -> NDArray[np.uint8]:
    """The ``(n, 3)`` colours of :func:`_colour_keys`' ints."""
    return np.stack([keys >> 16, (keys >> 8) & 255, keys & 255], axis=-1).astype(np.uint8)


class _PaletteMap:
    """Maps RGB frames onto one palette, nearest colour by colour (exact ones stay exact)."""

    _UNSEEN: Final = 255

    def __init__(self, palette: NDArray[np.uint8], image_module: Any) -> None:
        if len(palette) > self._UNSEEN:
            raise ValueError(f"palette must have < {self._UNSEEN} colours, got {len(palette)}")
        self._palette = palette
        self._flat = palette.ravel().tolist()
        self._image = image_module
        self._index = np.full(1 << 24, self._UNSEEN, dtype=np.uint8)  # one entry per colour

    def __call__(self, image: Any) -> Any:
        """``image`` as a ``P`` image of the palette."""
        keys = _colour_keys(image)
        index = self._index[keys]
        new = np.unique(keys[index == self._UNSEEN])
        if new.size:
            colours = _key_colours(new).astype(np.int32)
            diff = colours[:, np.newaxis] - self._palette.astype(np.int32)
            self._index[new] = (diff**2).sum(axis=-1).argmin(axis=1)
            index = self._index[keys]
        out = self._image.fromarray(index)
        out.putpalette(self._flat)
        return out


def render_frames(
    results: Sequence[EvalResult] | Mapping[Any, EvalResult],
    *,
    fps: int = 25,
    max_seconds: float | None = None,
    panel_width: int = 240,
    torque_scale: float | tuple[float, float] | None = None,
) -> Iterator[NDArray[np.uint8]]:
    """The frames :func:`write_video` encodes, as ``(H, W, 3)`` uint8 arrays.

    Arguments are checked at the call; the renderer starts when iteration does.

    Args:
        results: See :func:`write_video`.
        fps: See :func:`write_video`.
        max_seconds: See :func:`write_video`.
        panel_width: See :func:`write_video`.
        torque_scale: See :func:`write_video`.

    Returns:
        An iterator whose frame ``f`` shows simulated time ``f / fps``.

    Raises:
        TypeError: As :func:`write_video`.
        ValueError: As :func:`write_video`.
    """
    spec = _clip_spec(results, fps, max_seconds, panel_width, torque_scale)

    def frames() -> Iterator[NDArray[np.uint8]]:
        clip = _Clip(spec)
        try:
            for f in range(spec.n_frames):
                yield np.asarray(clip.frame(f))
        finally:
            clip.close()

    return frames()


def write_video(
    results: Sequence[EvalResult] | Mapping[Any, EvalResult],
    path_stem: str | os.PathLike[str],
    *,
    fps: int = 25,
    max_seconds: float | None = None,
    formats: Sequence[str] = VIDEO_FORMATS,
    panel_width: int = 240,
    torque_scale: float | tuple[float, float] | None = None,
) -> list[Path]:
    """Write a side-by-side animation of several policies on one scenario.

    One panel per result, left to right in the order given, each drawn by the env's renderer
    from episode 0's trajectory and headed by the policy's name; a title row names the scenario
    and the torque of a full arc, and shows the simulated time. The clip plays in real time.

    Args:
        results: Results of the policies on one scenario (a sequence, or a mapping such as
            :func:`~agents.eval.compare.run_compare`'s, whose values are used), each with
            episode 0's trajectory kept (``trajectories="first"`` or ``"all"``).
        path_stem: Output path without suffix: ``<path_stem>.mp4`` and ``<path_stem>.gif``
            (parent folders are created). Each file is written under a temporary name and
            renamed when complete.
        fps: Frames per second of simulated (and played) time, in ``[1, 50]``; the 100 Hz
            control steps are sampled at this rate. A divisor of 100 (25, 20, 50) keeps the
            GIF's timing exact.
        max_seconds: Show only the first ``max_seconds`` seconds (``None``: the whole episode).
        formats: Which of ``"mp4"`` (H.264) and ``"gif"`` to write.
        panel_width: Width (and height of the arm drawing) of each panel in pixels, >= 96. The
            frame is padded to a multiple of 16 pixels each way.
        torque_scale: Torque (N·m) drawn as a full arc, one number or one per joint, the same in
            every panel; ``None``: the smallest torque limit among ``results``.

    Returns:
        The written paths, in the order of ``formats``.

    Raises:
        TypeError: If ``results`` holds something other than an ``EvalResult``, or an option
            has the wrong type.
        ValueError: If ``results`` is empty, mixes scenarios or lacks episode 0's trajectory,
            or an option is out of range (each message names the parameter).
        ImportError: If the ``video`` extra is not installed (``pip install
            "two-link-arm[video]"``).
    """
    spec = _clip_spec(results, fps, max_seconds, panel_width, torque_scale)
    if isinstance(formats, str):
        formats = (formats,)
    if not isinstance(formats, Iterable):
        raise TypeError(f"formats must be a sequence of {list(VIDEO_FORMATS)}, got {formats!r}")
    formats = tuple(formats)
    if not formats or len(set(formats)) < len(formats) or set(formats) - set(VIDEO_FORMATS):
        raise ValueError(f"formats must be distinct names of {list(VIDEO_FORMATS)}, got {formats}")
    stem = Path(path_stem)
    if stem.suffix.lower() in {f".{f}" for f in VIDEO_FORMATS}:
        raise ValueError(f"path_stem must be a path without a video suffix, got {str(stem)!r}")

    image_module = _require("PIL.Image")
    ffmpeg = _require("imageio_ffmpeg") if "mp4" in formats else None
    clip = _Clip(spec)
    paths = {f: stem.parent / f"{stem.name}.{f}" for f in formats}
    partial = {f: p.with_name(p.name + ".partial") for f, p in paths.items()}
    mp4 = None
    try:
        stem.parent.mkdir(parents=True, exist_ok=True)
        if ffmpeg is not None:
            mp4 = ffmpeg.write_frames(
                str(partial["mp4"]),
                clip.size,
                fps=spec.fps,
                codec="libx264",
                quality=MP4_QUALITY,
                pix_fmt_out="yuv420p",
                macro_block_size=MACRO_BLOCK,
                output_params=["-movflags", "+faststart", "-f", "mp4"],
            )
            mp4.send(None)  # starts ffmpeg
        to_gif = _PaletteMap(clip.palette(), image_module) if "gif" in formats else None
        gif_frames = []
        for k in range(spec.n_frames):
            image = clip.frame(k)
            if mp4 is not None:
                mp4.send(image.tobytes())
            if to_gif is not None:
                gif_frames.append(to_gif(image))
        if mp4 is not None:
            mp4.close()  # waits for ffmpeg to finish the file
        if to_gif is not None:
            gif_frames[0].save(
                partial["gif"],
                format="GIF",
                save_all=True,
                append_images=gif_frames[1:],
                duration=round(1000 / spec.fps),
                loop=0,
            )
        for fmt in formats:
            os.replace(partial[fmt], paths[fmt])
    finally:
        if mp4 is not None:
            mp4.close()
        clip.close()
        for p in partial.values():
            p.unlink(missing_ok=True)
    return [paths[f] for f in formats]
