"""The clip writer: frames in, a GIF that gives them back, written in one piece."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageSequence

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
    nearest = ((want[:, None] - palette[None]) ** 2).sum(-1).min(1)
    np.testing.assert_array_equal(((got - want) ** 2).sum(-1), nearest)  # no colour is further than it must be
    assert (nearest == 0).mean() > 0.8  # the palette is the clip's own colours, not a coarse cube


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
