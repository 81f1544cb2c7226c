"""Videos of grasp episodes: gymnasium's ``RecordVideo``, keeping every frame of the motion.

One GraspTuple-v0 step is a whole grasp (descent, closing, lift, hold: a few seconds of simulated time).
With ``render_mode="rgb_array_list"`` the env records the third-person view at ``render_fps`` during the
step, and ``render()`` returns those frames. Gymnasium's ``RecordVideo`` (1.x) takes one frame per
``render()``: given a list it keeps only the last frame (the lifted pose), so a plain ``RecordVideo``
shows two frames per episode. :class:`RecordEpisodeVideo` keeps them all.

    env = RecordEpisodeVideo(gym.make("GraspTuple-v0", render_mode="rgb_array_list"), "runs/videos")
"""

from __future__ import annotations

import numpy as np
from gymnasium import logger
from gymnasium.wrappers import RecordVideo


class RecordEpisodeVideo(RecordVideo):
    """``gymnasium.wrappers.RecordVideo`` that records every frame a list-rendering env returns.

    Its arguments are ``RecordVideo``'s. With an ``rgb_array`` env it records as ``RecordVideo`` does (one
    frame per reset and step); with ``rgb_array_list`` (the frames of the grasp's motion) every frame goes
    into the video, at the env's ``render_fps``. The frames it records are not handed back by a later
    ``render()`` of the wrapper (gymnasium's keeps them for that, without bound).
    """

    def _capture_frame(self) -> None:
        rendered = self.env.render()
        frames = rendered if isinstance(rendered, list) else [rendered]
        arrays = [frame for frame in frames if isinstance(frame, np.ndarray)]
        if len(arrays) != len(frames):
            self.stop_recording()
            logger.warn(
                f"Recording stopped: render() must return numpy arrays (or lists of them), got "
                f"{type(rendered).__name__}"
            )
            return
        self.recorded_frames.extend(arrays)
