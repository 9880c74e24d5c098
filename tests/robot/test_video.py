"""The clip writer: frames in, a GIF that gives them back, written in one piece."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageSequence

from hmmr_bullet.atomic import FILE_MODE
from hmmr_bullet.errors import RobotError
from hmmr_bullet.robot import video
from hmmr_bullet.robot.video import VideoRecorder


def _frames(n_colours: int, n_frames: int = 12, seed: int = 0) -> list[np.ndarray]:
    """Frames of 48 x 64 pixels drawn from ``n_colours`` colours, each frame different."""
    rng = np.random.default_rng(seed)
    colours = rng.choice(1 << 24, size=n_colours, replace=False)
    rgb = np.stack([colours >> 16, (colours >> 8) & 255, colours & 255], axis=1).astype(np.uint8)
    # a skewed draw, so that "the colours seen most often" is a real order
    weights = rng.permutation(np.linspace(1.0, 3.0, n_colours))
    return [rgb[rng.choice(n_colours, size=(48, 64), p=weights / weights.sum())] for _ in range(n_frames)]


def _decoded(path) -> tuple[np.ndarray, list[int]]:
    with Image.open(path) as im:
        frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]
        durations = [f.info["duration"] for f in ImageSequence.Iterator(im)]
    return np.stack(frames), durations


def _write(tmp_path, frames, fps=VideoRecorder.FPS):
    video = VideoRecorder(tmp_path / "clip.gif", fps=fps)
    for f in frames:
        video.add(f)
    video.close()
    return video.path


def test_a_clip_of_up_to_256_colours_comes_back_exactly(tmp_path):
    frames = _frames(256)
    got, durations = _decoded(_write(tmp_path, frames, fps=25.0))
    np.testing.assert_array_equal(got, np.stack(frames))
    assert durations == [40] * len(frames)


@pytest.mark.parametrize("block", [video.NEAREST_BLOCK, 7])  # 7: the colours outside the palette in several blocks
def test_more_colours_keep_the_commonest_and_take_the_nearest_for_the_rest(tmp_path, monkeypatch, block):
    monkeypatch.setattr(video, "NEAREST_BLOCK", block)
    frames = _frames(300)
    got, _ = _decoded(_write(tmp_path, frames))
    want = np.stack(frames).reshape(-1, 3).astype(int)
    got = got.reshape(-1, 3).astype(int)
    palette = np.unique(got, axis=0)
    assert len(palette) <= 256
    colours, inverse = np.unique(want, axis=0, return_inverse=True)  # each pixel's distance is its colour's
    nearest = ((colours[:, None] - palette[None]) ** 2).sum(-1).min(1)[inverse.reshape(-1)]
    np.testing.assert_array_equal(((got - want) ** 2).sum(-1), nearest)  # no colour is further than it must be
    assert (nearest == 0).mean() > 0.8  # the palette is the clip's own colours, not a coarse cube


def test_a_small_objects_few_shades_keep_their_colour_beside_many_common_ones(tmp_path):
    # 400 common grey-blue colours fill the frames; 8 green shades cover 3 pixels each
    # (path markers): the 256 most common colours alone would give them a grey-blue
    rng = np.random.default_rng(3)
    common = rng.choice(64 ** 3, size=400, replace=False)
    common = np.stack([common >> 12, (common >> 6) & 63, common & 63], axis=1) + 100
    greens = np.stack([np.full(8, 20), np.linspace(150, 200, 8).astype(int), np.full(8, 40)], axis=1)
    frames = []
    for _ in range(12):
        f = common[rng.integers(0, len(common), size=(48, 64))]
        f.reshape(-1, 3)[rng.choice(48 * 64, size=24, replace=False)] = np.repeat(greens, 3, axis=0)
        frames.append(f.astype(np.uint8))
    got, _ = _decoded(_write(tmp_path, frames))
    want = np.stack(frames).astype(int)
    green = want[..., 0] == 20
    assert green.sum() == 12 * 24
    np.testing.assert_array_equal(got[green], want[green])
    assert np.abs(got - want).max() <= 8  # a dropped common colour takes a close one


def test_the_palette_keeps_every_colour_that_fits_then_the_commonest_and_the_furthest():
    colours = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [200, 0, 0]])
    np.testing.assert_array_equal(video.palette_of(colours, np.ones(4), size=4), np.arange(4))
    counts = np.array([50, 40, 30, 1])
    assert sorted(video.palette_of(colours, counts, size=2)) == [0, 3]  # the commonest, then the furthest
    assert sorted(video.palette_of(colours, counts, size=3)) == [0, 2, 3]  # 2 is further from both than 1


def test_a_clip_of_camera_like_colours_gets_a_palette_per_frame(tmp_path, monkeypatch):
    monkeypatch.setattr(video, "palette_of", None)  # the one-palette path is not taken
    rng = np.random.default_rng(4)
    frames = [rng.integers(0, 256, size=(48, 64, 3), dtype=np.uint8) for _ in range(3)]
    assert len(np.unique(np.concatenate(frames).reshape(-1, 3), axis=0)) > video.FLAT_COLOURS
    got, durations = _decoded(_write(tmp_path, frames))
    assert got.shape == (3, 48, 64, 3) and durations == [50] * 3
    assert np.abs(got.astype(int) - np.stack(frames)).mean() < 20  # Pillow's own palette, close to each frame


def test_a_clip_that_cannot_be_written_is_one_line_and_leaves_nothing(tmp_path):
    (tmp_path / "clip.gif").mkdir()
    with pytest.raises(RobotError, match=r"clip\.gif: cannot write") as info:
        _write(tmp_path, _frames(8, n_frames=2))
    assert "\n" not in str(info.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.gif"]


def test_an_mp4_is_written_in_one_piece(tmp_path):
    import imageio_ffmpeg  # a dependency (pyproject.toml): missing means a broken install, which fails here

    video = VideoRecorder(tmp_path / "clip.mp4", fps=10.0)
    for f in _frames(8, n_frames=6):
        video.add(f)
    video.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.mp4"]  # the temporary file is gone
    assert imageio_ffmpeg.count_frames_and_secs(str(video.path)) == (6, 0.6)
    assert video.path.stat().st_mode & 0o777 == FILE_MODE  # as every result, not the temporary file's 0600
