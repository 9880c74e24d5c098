"""Whether the PyBullet window can open (robot/gui.py): PyBullet itself, failing to reach an
X server, ends the whole process with exit 1, so the server is asked first."""

import ctypes.util
import sys

import pytest

from hmmr_bullet.robot.gui import display_problem


@pytest.fixture
def linux(monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    return monkeypatch


def test_no_display_is_named(linux):
    linux.delenv("DISPLAY", raising=False)
    assert display_problem() == "it needs a display, and DISPLAY is not set"
    linux.setenv("WAYLAND_DISPLAY", "wayland-0")  # a Wayland session: PyBullet's own to try
    assert display_problem() is None


def test_a_display_name_that_is_not_text_is_named_not_a_traceback(linux):
    linux.setenv("DISPLAY", "\udcff:0")  # how Python holds a byte of another encoding in the environment
    x11 = ctypes.util.find_library("X11") is not None
    assert display_problem() == ("it cannot reach the X server of DISPLAY=\udcff:0" if x11 else None)


def test_an_x_server_that_does_not_answer_is_named(linux):
    """A display no server listens on (the number is far above any a session uses). Where
    libX11 is not installed PyBullet's window cannot load either, and says so itself."""
    linux.setenv("DISPLAY", ":4093")
    if ctypes.util.find_library("X11") is None:
        assert display_problem() is None
    else:
        assert display_problem() == "it cannot reach the X server of DISPLAY=:4093"

