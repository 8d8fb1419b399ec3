"""Filming a trial offscreen: a side camera, an MP4 video and a filmstrip PNG.

Used by `protocols.replay` (see there for the command). MuJoCo reads
MUJOCO_GL once, when first imported: set it before (`replay` chooses OSMesa,
else EGL).
"""
import dataclasses
import math
import os
import warnings
from typing import Optional

import numpy as np

from protocols.trials import trial


class NoGL(RuntimeError):
  """No OpenGL context could be made for offscreen rendering."""


# --- Filming. ------------------------------------------------------------------------

FEET_COLOURS = {"left": "#1f77b4", "right": "#d62728"}
NEAR_RGBA = (0.9, 0.15, 0.15, 1.0)
FAR_RGBA = (0.15, 0.35, 0.95, 1.0)
POST_HEIGHT = 1.2  # m, the edge posts above their surface
POST_BEHIND = 0.9  # m beyond the centre line (+y): behind the robot, as the camera sees it
NUMBERED_STEPS = 4  # steps either side of the edge numbered on a filmstrip (more clutter)


@dataclasses.dataclass(frozen=True)
class Film:
  """What to film: a video (MP4 at `fps`, real time), a filmstrip (a frame
  every `every` s and the last), both, at width x height pixels."""
  video: Optional[str] = None
  filmstrip: Optional[str] = None
  width: int = 640
  height: int = 352
  fps: float = 25.0
  every: float = 0.4

  def __post_init__(self):
    if not (self.video or self.filmstrip):
      raise ValueError("a Film needs a video or a filmstrip path")
    if self.width < 16 or self.height < 16:
      raise ValueError(f"frames of {self.width} x {self.height} pixels are too small")
    if self.video and (self.width % 16 or self.height % 16):
      # H.264 in yuv420p wants whole macroblocks; imageio would resize quietly.
      raise ValueError(f"video frames must be multiples of 16 pixels, got "
                       f"{self.width} x {self.height}")
    if self.fps <= 0 or self.every <= 0:
      raise ValueError("--fps and --every must be positive")

  def for_trial(self, row):
    """This Film with paths naming one trial (when several are filmed)."""
    def numbered(path):
      if not path:
        return path
      stem, extension = os.path.splitext(path)
      return f"{stem}-L{row['level_index']}-T{row['trial_index']}{extension}"
    return dataclasses.replace(self, video=numbered(self.video),
                               filmstrip=numbered(self.filmstrip))

  def scene(self, scene, criteria):
    """`scene` filming itself with this Film (criteria: the procedure's, to frame the landing)."""
    return FilmedScene(scene, self, criteria)


def video_frame_count(control_steps, control_timestep, fps):
  """Frames in a trial's video: one at the start and one every stride steps."""
  return control_steps // _stride(1.0 / fps, control_timestep) + 1


def _stride(seconds, control_timestep):
  return max(1, int(round(seconds / control_timestep)))


class SideCamera:
  """A fixed free camera beside the apparatus, looking along +y so that the
  walk runs left to right, framing the trial from its start to past the
  landing's success line; renders frames with the apparatus's edges marked
  by posts (scene decorations: the model is not changed)."""

  def __init__(self, physics, apparatus, spec, criteria, width, height):
    import mujoco  # pylint: disable=import-outside-toplevel
    self._mujoco, self._physics, self.apparatus = mujoco, physics, apparatus
    self.width, self.height = width, height
    model = physics.model.ptr
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    try:
      self._renderer = mujoco.Renderer(model, height, width)
    except Exception as error:  # pylint: disable=broad-except  # any GL failure
      backend = os.environ.get("MUJOCO_GL", "")
      raise NoGL(f"no OpenGL context with MUJOCO_GL={backend!r}: {str(error).rstrip('.')}. "
                 "For software rendering install OSMesa (Debian: apt-get install -y "
                 "libosmesa6) and set MUJOCO_GL=osmesa") from error
    start = apparatus.near_edge_x - spec.start_distance - 0.6
    end = apparatus.far_edge_x + criteria.success_distance + 0.6
    half_fov = math.radians(model.vis.global_.fovy) / 2
    across = math.atan(math.tan(half_fov) * width / height)
    low = min(apparatus.approach_height, apparatus.landing_height)
    self.camera = mujoco.MjvCamera()
    self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    self.camera.lookat[:] = ((start + end) / 2, apparatus.centre_y,
                             (apparatus.approach_height + low) / 2 + 0.5)
    self.camera.distance = 1.05 * (end - start) / 2 / math.tan(across)
    self.camera.azimuth, self.camera.elevation = 90.0, -8.0
    self._posts = [(apparatus.near_edge_x, apparatus.approach_height, NEAR_RGBA)]
    if apparatus.far_edge_x > apparatus.near_edge_x:
      self._posts.append((apparatus.far_edge_x, apparatus.landing_height, FAR_RGBA))

  def render(self):
    renderer, mujoco = self._renderer, self._mujoco
    renderer.update_scene(self._physics.data.ptr, camera=self.camera)
    scene = renderer.scene
    for x, z, rgba in self._posts:
      y = self.apparatus.centre_y
      for size, position in (((0.02, 0.02, POST_HEIGHT / 2), (x, y + POST_BEHIND,
                                                              z + POST_HEIGHT / 2)),
                             ((0.012, POST_BEHIND, 0.004), (x, y, z + 0.004))):
        if scene.ngeom < scene.maxgeom:
          mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX,
                              np.array(size), np.array(position), np.eye(3).ravel(),
                              np.array(rgba, np.float32))
          scene.ngeom += 1
    left, right = scene.camera[0], scene.camera[1]  # the stereo eyes (the same if mono)
    self._view = dict(position=(np.array(left.pos) + np.array(right.pos)) / 2,
                      forward=np.array(left.forward), up=np.array(left.up),
                      near=left.frustum_near, centre=left.frustum_center,
                      width=left.frustum_width, top=left.frustum_top,
                      bottom=left.frustum_bottom)
    return renderer.render()

  def project(self, points):
    """Pixel (column, row) of world points (N, 3), as in the last render."""
    view = self._view
    relative = np.atleast_2d(points) - view["position"]
    # Onto the near plane, then as OpenGL's frustum maps it to [-1, 1].
    depth = relative @ view["forward"]
    across = relative @ np.cross(view["forward"], view["up"]) * view["near"] / depth
    upward = relative @ view["up"] * view["near"] / depth
    top, bottom = view["top"], view["bottom"]
    # A frustum width of 0 means: from the viewport's aspect ratio (MuJoCo's rule).
    half_width = view["width"] or self.width / self.height * (top - bottom) / 2
    u = (across - view["centre"]) / half_width
    v = (upward - (top + bottom) / 2) / ((top - bottom) / 2)
    return np.stack([(u + 1) / 2 * self.width, (1 - v) / 2 * self.height], axis=-1)

  def edge_labels(self):
    """(text, pixel, horizontal alignment) of each post's top: 'near' to its
    left, 'far' to its right, so that a narrow gap's labels do not overlap."""
    names = [("near edge", "right"), ("far edge", "left")] if len(self._posts) == 2 else [
        ("edge", "center")]
    tops = [(x, self.apparatus.centre_y + POST_BEHIND, z + POST_HEIGHT)
            for x, z, _ in self._posts]
    return [(text, pixel, align) for (text, align), pixel in
            zip(names, self.project(np.array(tops)))]

  def close(self):
    self._renderer.close()


class FilmedScene:
  """A scene that films itself: delegates to `scene` (one with .env.physics,
  the world's) and renders after the steps the film wants. Rendering only
  reads the physics, so the trial runs as it would unfilmed."""

  def __init__(self, scene, film, criteria):
    if getattr(getattr(scene, "env", None), "physics", None) is None:
      raise ValueError("filming needs a scene with physics (the world's, "
                       "protocols.trials.trial:make_world_scene); this backend has none")
    self._scene, self._film, self._criteria = scene, film, criteria
    self._dt = float(scene.control_timestep)
    self._video_stride = _stride(1.0 / film.fps, self._dt)
    self._strip_stride = _stride(film.every, self._dt)
    self._camera, self._writer, self.strip = None, None, []

  @property
  def apparatus(self):
    return self._scene.apparatus

  @property
  def control_timestep(self):
    return self._scene.control_timestep

  def begin(self, spec):
    timestep = self._scene.begin(spec)
    self._camera = SideCamera(self._scene.env.physics, self._scene.apparatus, spec,
                              self._criteria, self._film.width, self._film.height)
    if self._film.video:
      self._writer = _video_writer(self._film.video, self._film.fps)
    self._steps = 0
    self._capture()
    return timestep

  def step(self, action):
    timestep = self._scene.step(action)
    self._steps += 1
    self._capture()
    return timestep

  def sample(self):
    return self._scene.sample()

  def _capture(self, last=False):
    to_video = self._writer is not None and self._steps % self._video_stride == 0 and not last
    to_strip = self._film.filmstrip and (self._steps % self._strip_stride == 0 or last)
    if not (to_video or to_strip):
      return
    image = self._camera.render()
    if to_video:
      with warnings.catch_warnings():
        # The first frame starts ffmpeg (fork + exec at once): JAX's warning that
        # a fork's child must not use its threads does not apply.
        warnings.filterwarnings("ignore", r"os\.fork\(\) was called", RuntimeWarning)
        self._writer.append_data(image)
    if to_strip:
      self.strip.append((trial.control_time(self._steps, self._dt), image))

  def finish(self, result):
    """Draws the filmstrip, with the trial's last frame."""
    if self._film.filmstrip:
      if self._steps % self._strip_stride:
        self._capture(last=True)
      draw_filmstrip(self._film.filmstrip, self.strip, self._camera, result)

  def close(self):
    """Closes the video (whole frames so far) and the renderer; idempotent."""
    if self._writer is not None:
      self._writer.close()
      self._writer = None
    if self._camera is not None:
      self._camera.close()
      self._camera = None


def _video_writer(path, fps):
  try:
    import imageio.v2 as imageio  # pylint: disable=import-outside-toplevel
  except ImportError as error:
    raise ValueError("--video needs imageio and imageio-ffmpeg: pip install imageio==2.38.1 "
                     "imageio-ffmpeg==0.8.1 (or pip install -e '.[video]')") from error
  return imageio.get_writer(path, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                            pixelformat="yuv420p", macro_block_size=16,
                            ffmpeg_log_level="error")


def draw_filmstrip(path, frames, camera, result, columns=4):
  """A montage of (time, image) frames, `columns` wide: the edges labelled,
  each step made by then marked (left blue, right red; the standing pose's
  initial contacts are not steps), the NUMBERED_STEPS either side of the edge
  with their step number from it (footfalls.csv's steps_from_edge)."""
  import matplotlib  # pylint: disable=import-outside-toplevel
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt  # pylint: disable=import-outside-toplevel
  from matplotlib import patheffects  # pylint: disable=import-outside-toplevel
  outline = patheffects.withStroke(linewidth=2, foreground="white")  # readable on any floor
  columns = min(columns, len(frames))
  rows = int(math.ceil(len(frames) / columns))
  panel = 3.6
  figure, axes = plt.subplots(rows, columns, squeeze=False, figsize=(
      panel * columns, panel * camera.height / camera.width * rows + 0.5))
  steps = [f for f in result.footfalls if not f.initial]
  pixels = camera.project(np.array([[f.x, f.y, f.z] for f in steps])) if steps else []
  labels = camera.edge_labels()
  for ax, (time, image) in zip(axes.ravel(), frames):
    ax.imshow(image)
    for text, (u, v), align in labels:
      ax.text(u, v, text, fontsize=6, ha=align, va="bottom", color="k")
    for footfall, (u, v) in zip(steps, pixels):
      if footfall.touchdown_time <= time + 1e-9:
        colour = FEET_COLOURS[footfall.foot]
        ax.plot(u, v, "o", ms=2.5, color=colour)
        number = footfall.steps_from_edge
        if number is not None and abs(number) <= NUMBERED_STEPS:
          ax.text(u, v - 4, f"{number:+d}", fontsize=7, color=colour, ha="center",
                  va="bottom", path_effects=[outline])
    ax.set_title(f"{time:.2f} s", fontsize=8)
  for ax in axes.ravel():
    ax.axis("off")
  spec, ending, apparatus = result.spec, result.ending, result.apparatus
  figure.suptitle(
      f"{spec.procedure} level {spec.level_index} (d = {spec.difficulty:g}, "
      f"{apparatus.natural_quantity} {apparatus.natural_value:.3g} {apparatus.natural_unit}), "
      f"{result.controller}, trial {spec.trial_index}: {ending.outcome} ({ending.reason}) "
      f"at {ending.time:g} s; footfalls: left blue, right red, step number from the edge",
      fontsize=8)
  figure.tight_layout()
  figure.savefig(path, dpi=150)
  plt.close(figure)


# --- The command. ----------------------------------------------------------------------
