"""``run --video`` and ``amosctl video`` write a playable MP4 in which the robot moves.

Decoded with OpenCV's own reader; the robot region is where the frames differ from the first one (the
camera follows the trunk, so a still robot would give near-identical frames on the flat ground).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from amosctl.app import RunRequest, run


def _frames(path: Path) -> list[np.ndarray]:
    import cv2

    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened(), f"{path} does not open as a video"
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return frames


@pytest.mark.gl
@pytest.mark.slow
def test_run_video_writes_a_playable_mp4_in_which_the_robot_moves(tmp_path: Path) -> None:
    log, mp4 = tmp_path / "walk.mcap", tmp_path / "walk.mp4"
    result = run(RunRequest(profile="flat", duration_s=3, log=str(log), video=str(mp4)))
    assert result.video_error is None and result.video == mp4
    frames = _frames(mp4)
    assert len(frames) >= 30 and frames[0].shape == (480, 640, 3)
    grey = np.array([f.mean(axis=2) for f in frames])
    assert grey[0].std() > 5  # something is drawn
    # the legs move in the middle of the picture, where the camera keeps the robot
    middle = grey[:, 120:400, 160:480]
    step_diff = np.abs(np.diff(middle, axis=0)).mean(axis=(1, 2))
    assert np.median(step_diff) > 0.2, step_diff
    moved = np.abs(middle[-1] - middle[0]) > 25
    assert moved.mean() > 0.002


@pytest.mark.gl
@pytest.mark.slow
def test_video_command_options_and_a_log_without_a_body_is_refused(tmp_path: Path) -> None:
    from amosctl.app.video import VideoRequest, video
    from amosctl.errors import ConfigError

    log = tmp_path / "walk.mcap"
    run(RunRequest(profile="flat", duration_s=1.5, log=str(log)))
    out = tmp_path / "small.mp4"
    result = video(VideoRequest(str(log), str(out), width=320, height=240, fps=20, distance_m=2.0))
    frames = _frames(out)
    assert len(frames) == result.frames and frames[0].shape == (240, 320, 3)
    assert result.fps == 20 and result.speed > 0
    again = video(VideoRequest(str(log), str(out), width=320, height=240))  # its own video: replaced
    assert again.path == out
    v1 = Path(__file__).parents[1] / "log" / "data" / "v1-log.mcap"
    with pytest.raises(ConfigError, match="no body geometry"):
        video(VideoRequest(str(v1), str(tmp_path / "none.mp4")))
    foreign = tmp_path / "foreign.mp4"
    foreign.write_bytes(b"not ours")
    with pytest.raises(ConfigError):
        video(VideoRequest(str(log), str(foreign)))
    assert foreign.read_bytes() == b"not ours"
