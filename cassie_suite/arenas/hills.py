"""Hills: a smooth random height field.

A 24 m x 24 m MuJoCo height field at 0.1 m spacing, centred on x = 5 m so
that it covers the start with room in every direction. Heights are white
noise smoothed by a Gaussian of 0.5 m (bumps 1.5-2 m across), scaled to a
peak-to-peak of (0.05 + 0.55 d) m, flat within 2 m of the start (rising
smoothly to full height by 4 m) and tapered to zero over the last 1.5 m of
the field, beyond which a ground plane lies at z = -0.02.

`height_at` interpolates on MuJoCo's own triangles (each cell is split along
the diagonal from its (row, col) corner to its (row + 1, col + 1) corner),
so it equals what a ray cast sees, not a smoother bilinear guess.
"""
from dm_control.mujoco.wrapper import mjbindings
import numpy as np

from cassie_suite.arenas import base
from cassie_suite.arenas import boxes

CENTER_X = 5.0
HALF_SIZE = 12.0
SPACING = 0.1
NUM = int(round(2 * HALF_SIZE / SPACING)) + 1  # Samples per side: 241.
SMOOTHING = 0.5  # Gaussian sigma, m.
MAX_ELEVATION = 0.6  # Peak-to-peak at d = 1; the field's vertical scale.
BASE_DEPTH = 0.5
# The plane around the field sits 2 cm down: at z = 0 it would share the
# field's flat parts and flicker through them in pictures. The field's
# border fades to 0, so leaving it is a 2 cm step, 10 m from the start.
PLANE_Z = -0.02
FLAT_RADIUS = 2.0
RAMP_END_RADIUS = 4.0
EDGE_TAPER = 1.5
_FFT_N = 256  # >= NUM; noise is generated periodic on this grid, then cropped.

_U0 = 1.0 - (CENTER_X - HALF_SIZE) / SPACING  # x -> cell coordinate, +1 for the ring.
_V0 = 1.0 + HALF_SIZE / SPACING
_LAST = NUM + 1 - 1e-9  # Clamp bound: cells 0 and NUM are the ring.

mjlib = mjbindings.mjlib


def amplitude(difficulty):
  """Peak-to-peak height (m) of the hills at `difficulty`."""
  return 0.05 + 0.55 * base.check_difficulty(difficulty)


def _smoothstep(t):
  t = np.clip(t, 0.0, 1.0)
  return t * t * (3 - 2 * t)


class Hills(base.TerrainArena):
  """Smooth random hills on a height field, with a plane around it."""

  terrain_name = "hills"

  def _build_terrain(self):
    self.ground = boxes.add_ground(self.mjcf_model, "ground", PLANE_Z,
                                   [0.36, 0.42, 0.46], [0.31, 0.37, 0.41])
    self.mjcf_model.asset.add(
        "texture", name="hills_tex", type="2d", builtin="checker", width=256, height=256,
        rgb1=[0.45, 0.55, 0.4], rgb2=[0.4, 0.5, 0.36], mark="edge", markrgb=[0.6, 0.65, 0.55])
    self.mjcf_model.asset.add("material", name="hills_mat", texture="hills_tex",
                              texrepeat=[12, 12], texuniform=False)
    axis = np.linspace(-HALF_SIZE, HALF_SIZE, NUM)
    x, y = np.meshgrid(axis + CENTER_X, axis, indexing="xy")  # Rows are y, columns x.
    edge = HALF_SIZE - np.maximum(np.abs(x - CENTER_X), np.abs(y))
    self._window = (_smoothstep((np.hypot(x, y) - FLAT_RADIUS) / (RAMP_END_RADIUS - FLAT_RADIUS))
                    * _smoothstep(edge / EDGE_TAPER))
    kx = np.fft.rfftfreq(_FFT_N, d=SPACING)[None, :]
    ky = np.fft.fftfreq(_FFT_N, d=SPACING)[:, None]
    self._filter = np.exp(-2 * (np.pi * SMOOTHING) ** 2 * (kx ** 2 + ky ** 2))
    self._draw(np.random.RandomState(self._build_seed))
    # The compiler rescales MJCF elevation data to [0, 1] (and lists rows from
    # +y down), so the compiled field's vertical size is this layout's highest
    # point; `regenerate` then switches to the fixed MAX_ELEVATION scale.
    self._hfield = self.mjcf_model.asset.add(
        "hfield", name="hills", nrow=NUM, ncol=NUM,
        size=[HALF_SIZE, HALF_SIZE, max(self._heights.max(), 1e-3), BASE_DEPTH],
        elevation=np.flipud(self._heights).ravel())
    self.terrain = self.mjcf_model.worldbody.add(
        "geom", name="hills", type="hfield", hfield="hills", pos=[CENTER_X, 0, 0],
        material="hills_mat", group=base.TERRAIN_GEOM_GROUP)

  def _draw(self, random_state):
    white = random_state.standard_normal((_FFT_N, _FFT_N))
    noise = np.fft.irfft2(np.fft.rfft2(white) * self._filter, s=white.shape)[:NUM, :NUM]
    noise = (noise - noise.min()) / (noise.max() - noise.min())
    # float32 because MuJoCo stores the field so; height_at then sees the
    # very numbers the collider and the ray caster use.
    data = (noise * self._window * amplitude(self.difficulty) / MAX_ELEVATION)
    self._data = data.astype(np.float32)
    self._heights = self._data.astype(float) * MAX_ELEVATION
    self._cells = _cell_coefficients(self._heights)

  def _regenerate(self, physics, random_state):
    self._draw(random_state)
    model = physics.model
    hfield = physics.bind(self._hfield)
    geom = physics.bind(self.terrain).element_id
    model.hfield_data[hfield.adr:hfield.adr + NUM * NUM] = self._data.ravel()
    model.hfield_size[hfield.element_id, 2] = MAX_ELEVATION
    # The field's bounds follow its vertical size (see boxes.py for why).
    model.geom_aabb[geom] = [0, 0, (MAX_ELEVATION - BASE_DEPTH) / 2,
                             HALF_SIZE, HALF_SIZE, (MAX_ELEVATION + BASE_DEPTH) / 2]
    model.geom_rbound[geom] = np.linalg.norm([HALF_SIZE, HALF_SIZE,
                                              max(MAX_ELEVATION, BASE_DEPTH)])
    boxes.refit_world_bvh(physics)
    # Only re-upload to an existing rendering context: creating one here would
    # open a GL context in every headless training worker.
    if getattr(physics, "_contexts", None):
      with physics.contexts.gl.make_current() as ctx:
        ctx.call(mjlib.mjr_uploadHField, physics.model.ptr, physics.contexts.mujoco.ptr,
                 hfield.element_id)

  @property
  def heights(self):
    """The field's heights (m), rows along y and columns along x (a copy)."""
    return self._heights.copy()

  def height_at(self, xy):
    xy = np.asarray(xy, dtype=float)
    # Cell coordinates, shifted by one so that a ring of flat cells around
    # the field catches every point off it (where the plane is). Clamping
    # with minimum/maximum: np.clip costs several times more.
    u = np.minimum(np.maximum(xy[..., 0] * (1 / SPACING) + _U0, 0.0), _LAST)
    v = np.minimum(np.maximum(xy[..., 1] * (1 / SPACING) + _V0, 0.0), _LAST)
    c = u.astype(np.intp)
    r = v.astype(np.intp)
    fu = u - c
    fv = v - r
    k = self._cells[r * (NUM + 1) + c]
    # Both triangles at once: the min() term is the kink along the diagonal.
    return k[..., 0] + fu * k[..., 1] + fv * k[..., 2] + np.minimum(fu, fv) * k[..., 3]


def _cell_coefficients(heights):
  """Per cell (h00, h10 - h00, h01 - h00, h11 - h10 - h01 + h00), ringed.

  Rows of the result follow cells (row r, column c) at index r * (NUM + 1) + c
  of a grid padded by one cell on every side; the padding is flat at the
  plane's height, which is what lies off the field.
  """
  h00, h10 = heights[:-1, :-1], heights[:-1, 1:]
  h01, h11 = heights[1:, :-1], heights[1:, 1:]
  ringed = np.zeros((NUM + 1, NUM + 1, 4))
  ringed[..., 0] = PLANE_Z
  ringed[1:-1, 1:-1] = np.stack([h00, h10 - h00, h01 - h00, h11 - h10 - h01 + h00], -1)
  return ringed.reshape(-1, 4)
