"""Episode videos from the env's renderer (``render_mode="rgb_array"``): GIF (Pillow) or MP4 (imageio-ffmpeg).

The renderer draws offscreen with pygame, so this works headless (``SDL_VIDEODRIVER=dummy``). Observed vehicles are
outlined in red, the ego is blue, the sensor ranges are shaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sb3_edsac.harness.evaluation.metrics import EpisodeTrace
from sb3_edsac.harness.evaluation.policies import make_policy
from sb3_edsac.harness.evaluation.protocol import make_env, run_episode

__all__ = ["record_video", "write_video"]


def write_video(frames: list[np.ndarray], path: str | Path, fps: float = 10.0) -> Path:
    """Write RGB frames (H, W, 3) uint8 to ``.gif`` or ``.mp4`` (by suffix).

    :param frames: the frames
    :param path: output file
    :param fps: frames per second (the env's policy frequency gives real time)
    :return: the path
    :raises ValueError: no frames or an unsupported suffix
    """
    import imageio.v2 as imageio  # optional extra (eval): only the videos need it

    path = Path(path)
    if not frames:
        raise ValueError("no frames to write")
    if path.suffix == ".gif":
        imageio.mimsave(path, [np.asarray(f, dtype=np.uint8) for f in frames], duration=1000.0 / fps, loop=0)
    elif path.suffix == ".mp4":
        # macro_block_size 1: keep the renderer's size (900x300 is not a multiple of 16)
        # the writer itself, not `as w`: imageio's stubs type __enter__ as returning the base class (no append_data)
        writer = imageio.get_writer(path, fps=fps, codec="libx264", quality=6, macro_block_size=1, ffmpeg_log_level="error")
        with writer:
            for f in frames:
                writer.append_data(np.asarray(f, dtype=np.uint8))
    else:
        raise ValueError(f"video path must end in .gif or .mp4, got {path.name!r}")
    return path


def record_video(
    policy: Any,
    path: str | Path,
    env_id: str = "edsac/Highway-v0",
    seed: int = 0,
    start_lane: int | None = 0,
    duration_s: float = 30.0,
    env_config: dict | None = None,
    fps: float | None = None,
    frame_every: int = 1,
    name: str | None = None,
    algo: str | None = None,
) -> tuple[Path, EpisodeTrace]:
    """Run one episode with rendering and write it as a video.

    :param policy: any policy spec of :func:`~sb3_edsac.harness.evaluation.policies.make_policy`
    :param path: ``.gif`` or ``.mp4``
    :param env_id: env id
    :param seed: reset seed
    :param start_lane: start lane
    :param duration_s: episode length (s)
    :param env_config: env config overrides
    :param fps: frames per second (default: real time, policy frequency / frame_every)
    :param frame_every: keep every n-th frame (smaller GIFs)
    :param name: policy label
    :param algo: algorithm of a zip
    :return: the path and the episode trace
    """
    env = make_env(env_id, duration_s, env_config, render_mode="rgb_array")
    frames: list[np.ndarray] = []
    try:
        adapter = make_policy(policy, env, name=name, algo=algo)
        trace = run_episode(env, adapter, seed, start_lane, frames=frames)
        freq = float(env.unwrapped.config["policy_frequency"])
    finally:
        env.close()
    frames = frames[:: max(int(frame_every), 1)]
    return write_video(frames, path, fps or freq / max(int(frame_every), 1)), trace
