"""`agv-aco drive`: plan on a map, drive the path in the simulator, print the run's metrics, write an animation.

The run is :func:`envs.eval.rollout.rollout`, the same as one row of ``agv-aco evaluate`` on the same
map file, planner spec, task and seed (same numbers); the frames are the env's ``rgb_array``
frames (map, planned path, next waypoints, driven trajectory, rays, the AGV's footprint), taken
while it drives. GIFs are written by Pillow, MP4s by imageio-ffmpeg or moviepy (``pip install
'agv-aco[video]'``); a missing encoder is refused before driving.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from agv_aco.maps import default_map
from agv_aco.validate import Int, Real, check_seed, output_file
from envs.cli.evaluate import run_env_kwargs
from envs.cli.plan import parse_cell, seed_arg
from envs.config import EnvConfig
from envs.eval.cases import MapCase, file_cases, task_case
from envs.eval.drivers import driver_factory
from envs.eval.rollout import COLUMNS, RolloutRecord, rollout
from envs.eval.specs import check_specs
from envs.render import AGV, AGV_FRONT, BLOCKED, FREE, GOAL, GRID, NEXT, PATH, RAY, START, TRACE, has_display
from envs.vehicle import BODY_TEXT

VIDEO_SUFFIXES = (".gif", ".mp4")
#: the colours of the env's frames: a GIF palette that keeps them exactly
PALETTE = (FREE, BLOCKED, GRID, PATH, NEXT, GOAL, START, TRACE, AGV, AGV_FRONT, RAY)
_PAL = np.array(PALETTE, dtype=np.uint8)
_KEYS = (_PAL[:, 0].astype(np.int64) << 16) | (_PAL[:, 1].astype(np.int64) << 8) | _PAL[:, 2]
_ORDER = np.argsort(_KEYS)


def to_indices(frame: np.ndarray) -> np.ndarray:
    """An RGB frame as (H, W) uint8 indices into :data:`PALETTE` (a third of the memory); RGB if a colour is not in it."""
    key = (frame[..., 0].astype(np.int64) << 16) | (frame[..., 1].astype(np.int64) << 8) | frame[..., 2]
    pos = np.searchsorted(_KEYS[_ORDER], key).clip(0, len(_KEYS) - 1)
    idx = _ORDER[pos]
    if not np.array_equal(_KEYS[idx], key):
        return frame
    return idx.astype(np.uint8)


def to_rgb(frame: np.ndarray) -> np.ndarray:
    """The RGB frame back from :func:`to_indices`."""
    return _PAL[frame] if frame.ndim == 2 else frame


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``agv-aco drive`` on the subcommand parsers."""
    p = sub.add_parser(
        "drive", help="plan, drive the AGV in the simulator, print the run's metrics and write a GIF/MP4",
        description="Plan a path on MAP with the planner spec, drive it with the pure-pursuit tracker in the pymunk "
                    "AGV simulator and print the run's metrics: the row `agv-aco evaluate` writes for the same map "
                    "file, spec, task and seed. --video writes an animation of the run (the map, the planned path, "
                    "the next waypoints, the driven trajectory, the rays and the AGV's footprint). Start and goal: "
                    "--start/--goal cells, or --task corners (default: the free cells nearest the corners in the "
                    "largest region) or random (seeded by --seed, as evaluate's --task random).",
    )
    p.add_argument("map", metavar="MAP", help="map file (MovingAI .map or 0/1 text), or 'default' for the built-in map")
    p.add_argument("--planner", default="aco-improved",
                   help="planner spec NAME[:key=value...] (or a driver spec PREFIX:ARG[:key=value...]); "
                        "default aco-improved")
    p.add_argument("--start", type=parse_cell, help="start cell ROW,COL (overrides --task)")
    p.add_argument("--goal", type=parse_cell, help="goal cell ROW,COL (overrides --task)")
    p.add_argument("--task", choices=["corners", "random"], default="corners",
                   help="start/goal when not given: nearest free cells to the corners (default) or a seeded random pair")
    p.add_argument("--seed", type=seed_arg, default=0, help="run seed (planner, start noise, random task; default 0)")
    p.add_argument("--footprint", default=BODY_TEXT, help=f"AGV LENGTH,WIDTH in m (default {BODY_TEXT})")
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                   help="extra AGVGridEnv argument, repeatable (e.g. --env max_speed=2 --env time_limit=200)")
    p.add_argument("--stuck-time", default="8", help="end the run as stuck after this many simulated seconds "
                                                      "without progress (default 8, as evaluate)")
    p.add_argument("--video", metavar="OUT.gif|OUT.mp4", help="write an animation of the run")
    p.add_argument("--fps", default="20", help="frames per second of the animation (default 20)")
    p.add_argument("--speed", default="4", help="simulated seconds per second of animation (default 4)")
    p.add_argument("--px", default=None, help="pixels per cell (default: about 480 pixels across the map, 4..24)")
    p.add_argument("--show", action="store_true", help="play the animation in a window (says so when there is no display)")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.set_defaults(func=run)


# --- inputs ------------------------------------------------------------------------------------------
def video_encoder(path: Path) -> str:
    """``pillow`` for a GIF; ``imageio-ffmpeg`` or ``moviepy`` for an MP4, else a ValueError saying what to install."""
    if path.suffix.lower() == ".gif":
        return "pillow"
    try:
        import imageio_ffmpeg  # noqa: F401

        return "imageio-ffmpeg"
    except ImportError:
        pass
    try:
        import moviepy  # noqa: F401

        return "moviepy"
    except ImportError:
        pass
    raise ValueError(f"--video {path}: writing MP4 needs an encoder: pip install 'agv-aco[video]' (imageio-ffmpeg) "
                     "or moviepy; or write a .gif (Pillow)")


def _case(map_arg: str, task: str, seed: int, start: Any, goal: Any) -> MapCase:
    """The map case `agv-aco evaluate --map-files MAP --task T --seed S [--start --goal]` would run."""
    if map_arg != "default":
        return file_cases([map_arg], task, seed, start, goal)[0]
    return task_case(default_map(), "default-20x20", task, seed, start, goal)


# --- recording -----------------------------------------------------------------------------------------
class FrameRecorder:
    """A driver for :func:`rollout` that drives with ``inner`` (default: pure pursuit) and keeps every k-th frame."""

    def __init__(self, every: int, px: int, inner: Any = None, planner: str = "astar"):
        self.every, self.inner = every, inner
        self.needs_plan = True if inner is None else bool(inner.needs_plan)
        self.planner = planner if inner is None else getattr(inner, "planner", "astar")
        self.env_kwargs = {**(getattr(inner, "env_kwargs", None) or {}), "render_mode": "rgb_array", "render_cell_px": px}
        self.frames: list[np.ndarray] = []
        self.env: Any = None
        self._steps = 0

    def bind(self, env: Any) -> None:
        from envs.tracking import PurePursuit

        self.env = env
        if self.inner is None:
            self.inner = PurePursuit.from_env(env)
        elif hasattr(self.inner, "bind"):
            self.inner.bind(env)

    def reset(self) -> None:
        self.inner.reset()
        self.frames, self._steps = [to_indices(self.env.render())], 0

    def act(self, obs: Any) -> Any:
        if self._steps and self._steps % self.every == 0:
            self.frames.append(to_indices(self.env.render()))
        self._steps += 1
        return self.inner.act(obs) if hasattr(self.inner, "act") else self.inner(obs)

    def finish(self) -> None:
        """Take the frame after the last step: the run's end (frames are taken before each step)."""
        if self.env is not None and self._steps:
            self.frames.append(to_indices(self.env.render()))


# --- writing -------------------------------------------------------------------------------------------
def write_gif(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """An animated GIF of the frames (RGB, or :func:`to_indices` frames kept exactly by the fixed palette), looping."""
    from PIL import Image

    pal = Image.new("P", (1, 1))
    flat = [v for c in PALETTE for v in c]
    pal.putpalette(flat + list(flat[-3:]) * (256 - len(PALETTE)))
    images = []
    for f in frames:
        if f.ndim == 2:
            im = Image.fromarray(f, "L").convert("P")
            im.putpalette(pal.getpalette())
        else:
            im = Image.fromarray(f, "RGB").quantize(palette=pal, dither=Image.Dither.NONE)
        images.append(im)
    images[0].save(path, save_all=True, append_images=images[1:], duration=max(20, round(1000 / fps)), loop=0,
                   optimize=False)


def write_mp4(path: Path, frames: list[np.ndarray], fps: int, encoder: str) -> None:
    """An H.264 MP4 (frames padded to even sizes for yuv420p)."""
    h, w = frames[0].shape[:2]
    ph, pw = h + h % 2, w + w % 2
    padded = [np.pad(to_rgb(f), ((0, ph - h), (0, pw - w), (0, 0)), mode="edge") for f in frames]
    if encoder == "imageio-ffmpeg":
        import imageio_ffmpeg

        gen = imageio_ffmpeg.write_frames(str(path), (pw, ph), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                          macro_block_size=1)
        gen.send(None)
        for f in padded:
            gen.send(np.ascontiguousarray(f))
        gen.close()
    else:
        try:
            from moviepy import ImageSequenceClip
        except ImportError:  # moviepy 1.x
            from moviepy.editor import ImageSequenceClip
        ImageSequenceClip(padded, fps=fps).write_videofile(str(path), codec="libx264", audio=False, logger=None)


def show(frames: list[np.ndarray], fps: int) -> str:
    """Play the frames in a matplotlib window if a display exists; returns what happened, in words."""
    if not has_display():
        return "--show: no display (DISPLAY and WAYLAND_DISPLAY are unset), so no window opens; use --video to watch"
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    im = ax.imshow(to_rgb(frames[0]))
    ax.set_axis_off()
    for f in frames[1:]:
        if not plt.fignum_exists(fig.number):
            break
        im.set_data(to_rgb(f))
        plt.pause(1.0 / fps)
    plt.show()
    return "--show: played in a window"


# --- the command ---------------------------------------------------------------------------------------
def _summary(rec: RolloutRecord) -> str:
    if not rec.plan_success:
        return f"no plan: {rec.reason}"
    outcome = f"reached the goal in {rec.time_to_goal_s:.1f} s" if rec.success else rec.reason
    return (f"{outcome}: {rec.collisions:g} collision(s), contact {rec.contact_time_s:.2f} s, min clearance "
            f"{rec.min_clearance:.3f} m, driven {rec.driven_length:.2f} m of a {rec.planned_length:.2f} m plan "
            f"({rec.turns:g} planned turns)")


def run(args: argparse.Namespace) -> int:
    """Check every argument, plan and drive once, print the metrics, write the video; 1 if the run failed."""
    (spec,) = check_specs([args.planner])
    seed = int(check_seed("--seed", args.seed) or 0)
    env_kwargs = run_env_kwargs(args.env, args.footprint, "drive")
    stuck = Real(0.0, low_open=True).parse("--stuck-time", args.stuck_time)
    fps = Int(1, 50).parse("--fps", args.fps)
    speed = Real(0.0, 1000.0, low_open=True).parse("--speed", args.speed)
    video = output_file(args.video, "--video", suffix=VIDEO_SUFFIXES) if args.video else None
    encoder = video_encoder(video) if video is not None else None
    case = _case(args.map, args.task, seed, args.start, args.goal)
    px = Int(1, 200).parse("--px", args.px) if args.px is not None else max(4, min(24, 480 // max(case.grid.shape)))
    cfg = EnvConfig(**env_kwargs, map=case.grid, start=case.start, goal=case.goal,
                    planner=None)  # every env argument checked against this map before driving
    step_dt = cfg.physics_dt * cfg.frame_skip
    every = max(1, round(speed / (fps * step_dt)))

    recorder = None
    if video is not None or args.show:
        inner = None
        if spec.kind == "driver":
            from envs.rl.drivers import register_driver_kinds

            register_driver_kinds()
            factory = driver_factory(spec.name)
            if factory is None:
                raise ValueError(f"bad spec {spec.text!r}: driver kind {spec.name!r} is not registered")
            inner = factory(spec.arg, dict(spec.options))
        recorder = FrameRecorder(every, px, inner, planner=spec.text)
    elif spec.kind == "driver":
        from envs.rl.drivers import register_driver_kinds

        register_driver_kinds()
    rec = rollout(case.grid, case.start, case.goal, spec, seed,
                  map_id=case.map_id, env_kwargs=env_kwargs, stuck_time_s=stuck, driver=recorder)
    row = rec.to_row()
    if args.json:
        print(json.dumps({k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}))
    else:
        width = max(len(c) for c in COLUMNS)
        for c in COLUMNS:
            v = row[c]
            print(f"{c:<{width}}  {v:.6g}" if isinstance(v, float) else f"{c:<{width}}  {v}")
        print(_summary(rec))
    if recorder is not None:
        recorder.finish()
        frames = recorder.frames
        if not frames:
            print("no video: nothing was driven", file=sys.stderr)
            return 1
        if video is not None:
            if encoder == "pillow":
                write_gif(video, frames, fps)
            else:
                write_mp4(video, frames, fps, encoder)
            print(f"video: {video} ({len(frames)} frames, {len(frames) / fps:.1f} s at {fps} fps, every {every} "
                  f"step(s) of {step_dt:g} s: {every * step_dt * fps:g}x real time)",
                  file=sys.stderr if args.json else sys.stdout)
        if args.show:
            print(show(frames, fps), file=sys.stderr)
    return 0 if rec.success else 1
