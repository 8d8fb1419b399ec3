"""The walking task: follow velocity commands in step with the clock.

One Task class for the blind and the visually guided phases. Everything a
control step needs (reward terms, fall checks) is computed once, in
`after_step`, and kept for the reward, the discount and the logs.
"""
import collections

import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable
from dm_env import specs

from cassie_suite.arenas import base as arena_base
from cassie_suite.arenas import height_map as height_map_lib
from cassie_suite.tasks import assistance as assistance_lib
from cassie_suite.tasks import clock as clock_lib
from cassie_suite.tasks import commands as commands_lib
from cassie_suite.tasks import rewards
from cassie_suite.tasks import termination
from cassie_suite.walkers import cassie as cassie_lib
from cassie_suite.walkers import mirror

CONTROL_TIMESTEP = 0.02    # 50 Hz policy
PHYSICS_TIMESTEP = 0.0005  # 2 kHz PD and physics: 40 sub-steps per control step
TRAINING_EPISODE_STEPS = 300
# Visual actions (indices 10, 11) are offsets from the nominal clock:
# clock speed 1 + a in [0.5, 1.5] x nominal; right-leg phase offset a in
# [-0.25, 0.25] cycles. A zero residual leaves the blind clock unchanged.
CLOCK_SPEED_RANGE = (0.5, 1.5)
PHASE_OFFSET_RANGE = (-0.25, 0.25)
# Swing-clock transition fractions of the linear clock reward.
FORCE_TRANSITION, HEIGHT_TRANSITION = 0.2, 0.7
# `max_swing_force` is checked only after this many control steps (0.5 s):
# an episode starts at a random clock phase with both feet loaded, and the
# robot needs a moment to shift its weight in step with the clock.
SWING_LOAD_GRACE_STEPS = 25


def check_max_swing_force(force):
  """`force` if it is None or a positive number of newtons, else ValueError."""
  if force is not None and (isinstance(force, bool) or not isinstance(force, (int, float))
                            or not np.isfinite(force) or force <= 0):
    raise ValueError(f"max_swing_force must be a positive number of newtons or None, got {force!r}")
  return force


def check_velocity_window(seconds):
  """`seconds` if None or a number >= one control step, else ValueError."""
  if seconds is not None and (isinstance(seconds, bool) or not isinstance(seconds, (int, float))
                              or not np.isfinite(seconds) or seconds < CONTROL_TIMESTEP):
    raise ValueError(f"velocity_window must be None or seconds >= {CONTROL_TIMESTEP}, "
                     f"got {seconds!r}")
  return None if seconds is None else float(seconds)


def _check_flag(value, name):
  if not isinstance(value, (bool, np.bool_)):
    raise ValueError(f"{name} must be true or false, got {value!r}")
  return bool(value)


def check_stand_gait(stand_gait):
  return _check_flag(stand_gait, "stand_gait")


def check_observe_velocity(observe_velocity):
  return _check_flag(observe_velocity, "observe_velocity")


def check_approach(approach):
  """None, or {"distance": [lo, hi], "lateral": [lo, hi]} with lo <= hi,
  distances >= 0.3 m and sideways offsets within 1 m; else ValueError."""
  if approach is None:
    return None
  try:
    spec = {k: tuple(float(v) for v in approach[k]) for k in ("distance", "lateral")}
    unknown = set(approach) - set(spec)
  except (KeyError, TypeError, ValueError):
    spec, unknown = None, set()
  if (spec is None or unknown or any(len(v) != 2 or v[0] > v[1] for v in spec.values())
      or spec["distance"][0] < 0.3 or max(abs(v) for v in spec["lateral"]) > 1.0):
    raise ValueError('approach must be {"distance": [lo, hi], "lateral": [lo, hi]} (m, lo <= hi, '
                     f'distances >= 0.3, |lateral| <= 1), got {approach!r}')
  return spec


def _difficulty_sampler(difficulty):
  """A number, a (low, high) uniform range, or a callable(random_state)."""
  if callable(difficulty):
    return difficulty
  if isinstance(difficulty, (tuple, list)):
    low, high = (arena_base.check_difficulty(d) for d in difficulty)
    if low > high:
      raise ValueError(f"difficulty range must be (low, high) with low <= high, got {difficulty!r}")
    return lambda random_state: random_state.uniform(low, high)
  d = arena_base.check_difficulty(difficulty)
  return lambda random_state: d


class Walking(composer.Task):
  """Cassie walks on an arena, following (vx, vy, turn) commands."""

  def __init__(self, walker, arena, command=None, time_limit_steps=TRAINING_EPISODE_STEPS,
               difficulty=0.0, visual_actions=False, start=None,
               command_ranges=commands_lib.CommandRanges(), min_reward=None,
               height_map=False, max_swing_force=None, assistance=None, deadbands=None,
               reward_kernels=None, velocity_window=None, stand_gait=False,
               observe_velocity=False, approach=None, slow_down_free=False):
    """Args:
      walker: a `Cassie`.
      arena: a `TerrainArena`.
      command: fixed (vx, vy, turn), or None to draw commands in modes.
      time_limit_steps: control steps before truncation (discount 1).
      difficulty: the arena's difficulty: a number, a (low, high) range, or a
        callable(random_state) drawn at every reset.
      visual_actions: if True the action has 12 values: the 10 PD target
        offsets, the clock speed offset and the phase offset.
      start: callable(random_state, arena) -> (x, y, yaw) of the start pose;
        default: the origin, facing +x where the terrain is laid out along
        +x (all but flat ground), else a random heading.
      command_ranges: `CommandRanges` for drawn commands.
      min_reward: if set, a step reward below it ends the episode as a fall
        (the public framework used 0.4); None follows the study's criteria.
      height_map: if True the observation ends with the 20 x 30 ground-truth
        height map ahead of the robot (`arenas/height_map.py`), relative to
        the pelvis height.
      max_swing_force: if set (N), a foot carrying more than this while its
        clock says it is fully in swing ends the episode as a fall
        ("swing_load"; checked after the first `SWING_LOAD_GRACE_STEPS`
        steps): a training curriculum that rules out standing still
        on a running clock. None (the default) follows the study.
      assistance: None (the default, the study), or a fading virtual torque
        that holds the pelvis upright in training (`tasks/assistance.py`): a
        strength, or {"strength": s, "fade_steps": n}.
      deadbands: None (the framework's reward dead bands), or a
        `rewards.Deadbands` or dict {"velocity": m/s, "orientation":
        quaternion distance}: errors below them cost nothing. Narrower
        bands are a training choice that makes small heading errors count.
      reward_kernels: None (the framework's weights and scales), or
        {term: {"weight": w, "scale": s}} changing some terms
        (`rewards.with_kernels`), a training choice.
      velocity_window: None (the framework: the velocity terms see the
        pelvis velocity of each step), or seconds: they see its exponential
        moving average with this time constant (from rest at the episode's
        start). The pelvis sways sideways within every step; averaged over
        about a clock cycle (0.7 s) what is left is the drift.
      stand_gait: False (the framework: the clock runs the walking gait
        whatever the command, so a zero command asks for stepping in
        place), or True: while the command is all zero the clock runs the
        standing gait (swing ratios 0, both feet in stance), so the clock
        reward asks the robot to stand still, and the gait observation
        tells the policy so. Part of the controller's interface: a
        controller trained with it is evaluated with it.
      observe_velocity: False (the framework: no pelvis velocity in the
        observation, the policy infers it), or True: the observation gains
        `walker/heading_frame_velocity` after the robot state, the pelvis
        velocity in the commanded heading's frame, as the real robot's
        state estimator gives it. Part of the controller's interface.
      approach: None (the default: a test apparatus' episodes start at the
        origin, 3.5 m before the near edge), or {"distance": [lo, hi],
        "lateral": [lo, hi]}: they start a uniform distance (m) before the
        near edge and a uniform sideways offset (m) from the centre line,
        facing the apparatus. A training choice: the obstacle enters the
        height map only in the last 1.5 m of the approach.
      slow_down_free: False (the study), or True: the forward-velocity term
        costs nothing between 0 and the commanded speed (heading frame), so
        slowing down before an obstacle is not punished; above the command
        or backwards it costs as usual (`rewards.x_velocity`).
    """
    self._walker = walker
    self._arena = arena
    self._arena.add_free_entity(walker)
    self._commands = commands_lib.CommandSampler(command_ranges, fixed=command)
    self._clock = clock_lib.Clock()
    self._time_limit_steps = int(time_limit_steps)
    if self._time_limit_steps <= 0:
      raise ValueError(f"time limit must be positive, got {time_limit_steps} steps")
    self._difficulty = _difficulty_sampler(difficulty)
    self._visual_actions = bool(visual_actions)
    self._start = start
    self._approach = check_approach(approach)
    self._min_reward = min_reward
    self._max_swing_force = check_max_swing_force(max_swing_force)
    self._assistance = assistance_lib.Assistance.from_spec(assistance)
    self._deadbands = rewards.Deadbands.from_dict(deadbands)
    self._reward_terms = rewards.with_kernels(reward_kernels)
    self._velocity_window = check_velocity_window(velocity_window)
    self._stand_gait = check_stand_gait(stand_gait)
    self._slow_down_free = _check_flag(slow_down_free, "slow_down_free")
    self.set_timesteps(control_timestep=CONTROL_TIMESTEP, physics_timestep=PHYSICS_TIMESTEP)

    walker.observables.robot_state.enabled = True
    walker.observables.heading_frame_velocity.enabled = check_observe_velocity(observe_velocity)
    self._task_observables = collections.OrderedDict([
        ("command", observable.Generic(lambda physics: self._commands.command.copy())),
        ("gait", observable.Generic(lambda physics: self._clock.gait_observation())),
        ("clock", observable.Generic(lambda physics: self._clock.observation())),
    ])
    if height_map:
      self._task_observables["height_map"] = observable.Generic(self._height_map)
    for obs in self._task_observables.values():
      obs.enabled = True
    self._reset_episode_state()

  def _reset_episode_state(self):
    self._step_count = 0
    self._previous_action = None
    self._action = np.zeros(10)
    self._heading = 0.0
    self._velocity_average = np.zeros(3)
    self._fallen = False
    self._reward = 0.0
    self.reward_terms = {}
    self.end_reason = None
    # On a test apparatus: whether the robot has crossed it (the protocols'
    # success, `termination.beyond_far_edge` and upright), for training logs.
    self.crossed = False
    self._far_edge_x = None

  # --- Composition. ---------------------------------------------------------

  @property
  def root_entity(self):
    return self._arena

  @property
  def walker(self):
    return self._walker

  @property
  def arena(self):
    return self._arena

  @property
  def terrain_name(self):
    return self._arena.terrain_name

  @property
  def difficulty(self):
    return self._arena.difficulty

  @property
  def assistance(self):
    return self._assistance

  @property
  def deadbands(self):
    return self._deadbands

  @property
  def clock(self):
    return self._clock

  @property
  def command(self):
    return self._commands.command.copy()

  @property
  def heading(self):
    return self._heading

  @property
  def time_limit_steps(self):
    """Control steps after which an episode ends by the time limit."""
    return self._time_limit_steps

  @property
  def step_count(self):
    return self._step_count

  @property
  def task_observables(self):
    return self._task_observables

  @property
  def observables(self):
    # The walker's first, then the task's own: the order of the flattened
    # observation (35 robot state, [3 velocity,] 3 command, 4 gait, 4 clock).
    # (composer lists an entity's observables by name; the order is set here.)
    walker = self._walker.observables.as_dict()
    out = collections.OrderedDict()
    for name in ("walker/robot_state", "walker/heading_frame_velocity"):
      out[name] = walker.pop(name)
    out.update(walker)
    out.update(self._task_observables)
    return out

  def observation_layout(self):
    """(name, size) of each enabled observation, in order."""
    sizes = {"walker/robot_state": 35, "walker/heading_frame_velocity": 3, "command": 3,
             "gait": 4, "clock": 4, "height_map": int(np.prod(height_map_lib.SHAPE))}
    return [(name, sizes[name]) for name, obs in self.observables.items()
            if obs.enabled and name in sizes]

  def _height_map(self, physics):
    pelvis = self._walker.pelvis_position(physics)
    yaw = self._walker.pelvis_yaw(physics)
    return height_map_lib.height_map(self._arena, pelvis[:2], yaw, pelvis[2]).ravel()

  def mirror_maps(self):
    """Signed permutations that mirror the flattened observation and the action."""
    parts = {
        "walker/robot_state": mirror.robot_state_mirror(),
        "walker/heading_frame_velocity": mirror.velocity_mirror(),
        "command": ([0, 1, 2], [1, -1, -1]),
        # gait: [r_L, r_R, s_L, s_R]; clock: [sin L, cos L, sin R, cos R].
        "gait": ([1, 0, 3, 2], [1, 1, 1, 1]),
        "clock": ([2, 3, 0, 1], [1, 1, 1, 1]),
    }
    across, along = height_map_lib.SHAPE  # axis 0 runs right to left: flip it
    parts["height_map"] = (np.arange(across * along).reshape(across, along)[::-1].ravel(),
                           np.ones(across * along))
    obs_perm, obs_sign = mirror.concatenate([parts[n] for n, _ in self.observation_layout()])
    act = [mirror.action_mirror()]
    if self._visual_actions:
      act.append(([0, 1], [1, 1]))  # clock speed stays; the offset is a shift of the right leg
    act_perm, act_sign = mirror.concatenate(act)
    return MirrorMaps(obs_perm, obs_sign, act_perm, act_sign)

  def action_spec(self, physics):
    n = 12 if self._visual_actions else 10
    return specs.Array(shape=(n,), dtype=np.float64, name="pd_target_offsets")

  # --- Episode. -------------------------------------------------------------

  def after_compile(self, physics, random_state):
    self._walker.after_compile(physics, random_state)  # its index tables first
    ngeom = physics.model.ngeom
    self._is_fall_geom = np.zeros(ngeom, dtype=bool)
    self._is_fall_geom[self._walker.indices["fall_geoms"]] = True
    self._is_stumble_geom = np.zeros(ngeom, dtype=bool)
    self._is_stumble_geom[self._walker.indices["stumble_geoms"]] = True
    # Any geom that is not part of the walker is terrain.
    walker_geoms = np.array(physics.bind(self._walker.mjcf_model.find_all("geom")).element_id)
    self._is_terrain = np.ones(ngeom, dtype=bool)
    self._is_terrain[walker_geoms] = False

  def initialize_episode(self, physics, random_state):
    self._reset_episode_state()
    self._arena.regenerate(physics, self._difficulty(random_state), random_state)
    geometry = self._arena.geometry
    self._far_edge_x = None if geometry is None else float(geometry.far_edge_x)
    if self._start is not None:
      x, y, yaw = self._start(random_state, self._arena)
    elif self._approach is not None and geometry is not None:
      x = geometry.near_edge_x - random_state.uniform(*self._approach["distance"])
      centre = 0.0 if geometry.bridge_y is None else sum(geometry.bridge_y) / 2
      y, yaw = centre + random_state.uniform(*self._approach["lateral"]), 0.0
    elif self._arena.laid_out_along_x:
      x, y, yaw = 0.0, 0.0, 0.0
    else:
      x, y, yaw = 0.0, 0.0, random_state.uniform(-np.pi, np.pi)
    ground = float(self._arena.height_at(np.array([x, y])))
    self._walker.set_standing_pose(physics, (x, y), ground, yaw)
    self._heading = float(yaw)
    self._walker.heading_reference = self._heading
    self._clock.reset(random_state)
    self._commands.reset(random_state)
    self._set_gait()

  def before_step(self, physics, action, random_state):
    action = np.asarray(action, dtype=np.float64)
    n = 12 if self._visual_actions else 10
    if action.shape != (n,):
      raise ValueError(f"action must have shape ({n},), got {action.shape}")
    if not np.all(np.isfinite(action)):
      raise ValueError(f"action must be finite, got {action}")
    self._action = action[:10].copy()
    physics.data.ctrl[self._walker.indices["actuators"]] = action[:10] + cassie_lib.STANDING_OFFSET
    if self._assistance is not None:
      physics.data.xfrc_applied[self._walker.indices["pelvis_body"]] = self._assistance.wrench(
          self._walker.pelvis_quaternion(physics), self._walker.pelvis_angular_velocity(physics))
    if self._visual_actions:
      self._clock_speed = float(np.clip(1.0 + action[10], *CLOCK_SPEED_RANGE))
      self._clock.phase_offset = float(np.clip(action[11], *PHASE_OFFSET_RANGE))
    else:
      self._clock_speed = 1.0

  def after_step(self, physics, random_state):
    self._step_count += 1
    self._clock.advance(CONTROL_TIMESTEP, self._clock_speed)
    self._heading += self._commands.command[2] * CONTROL_TIMESTEP
    state = self._step_state(physics)
    self.reward_terms = rewards.reward_terms(state, self._reward_terms)
    self._reward = sum(self.reward_terms.values())
    self._previous_action = self._action
    self._fallen, self.end_reason = self._check_fall(physics, state)
    if self._far_edge_x is not None and not self.crossed and not self._fallen:
      self.crossed = (termination.beyond_far_edge(self._walker.pelvis_position(physics)[0],
                                                  self._far_edge_x)
                      and termination.upright(termination.up_z(state.pelvis_quat)))
    if not self._fallen and self._step_count >= self._time_limit_steps:
      self.end_reason = "time_limit"
    # The next step's command and heading reference.
    self._commands.step(self._step_count, random_state)
    self._set_gait()
    self._walker.heading_reference = self._heading

  def _set_gait(self):
    if self._stand_gait:
      self._clock.set_standing(not np.any(self._commands.command))

  def _step_state(self, physics):
    w = self._walker
    s = cassie_lib.unpack_sensors(w.sensor_block(physics))
    foot_xy = s["foot_pos"][:, :2]
    ground = self._arena.height_at(foot_xy)
    velocity = w.pelvis_linear_velocity(physics)
    tracked = None
    if self._velocity_window is not None:
      self._velocity_average += (velocity - self._velocity_average) * (
          CONTROL_TIMESTEP / self._velocity_window)
      tracked = self._velocity_average.copy()
    return rewards.StepState(
        command=self._commands.command, heading=self._heading,
        pelvis_velocity=velocity, tracked_velocity=tracked,
        pelvis_quat=w.pelvis_quaternion(physics),
        pelvis_angvel=w.pelvis_angular_velocity(physics),
        pelvis_linacc=s["pelvis_linacc"],
        foot_force=np.sqrt(np.einsum("ij,ij->i", s["foot_force"], s["foot_force"])),
        foot_speed=np.sqrt(np.einsum("ij,ij->i", s["foot_linvel"], s["foot_linvel"])
                           + np.einsum("ij,ij->i", s["foot_angvel"], s["foot_angvel"])),
        foot_height=s["foot_pos"][:, 2] - ground,
        foot_quat=s["foot_quat"],
        swing_force=self._clock.swing_weights(FORCE_TRANSITION),
        swing_height=self._clock.swing_weights(HEIGHT_TRANSITION),
        action=self._action, previous_action=self._previous_action,
        torque=w.motor_torques(physics), deadbands=self._deadbands,
        slow_down_free=self._slow_down_free)

  def _check_fall(self, physics, state):
    pelvis = self._walker.pelvis_position(physics)
    height = pelvis[2] - float(self._arena.height_at(pelvis[:2]))
    if termination.pelvis_too_low(height):
      return True, "pelvis_low"
    if self.body_contact(physics):
      return True, "body_contact"
    if self._min_reward is not None and self._reward < self._min_reward:
      return True, "low_reward"
    if (self._max_swing_force is not None and self._step_count > SWING_LOAD_GRACE_STEPS
        and np.any(
            (np.asarray(state.swing_force) >= 1.0) & (state.foot_force > self._max_swing_force))):
      return True, "swing_load"
    return False, None

  def body_contact(self, physics):
    """Name of an upper-body geom touching the terrain now (a fall), or ''."""
    return self._touching(physics, self._is_fall_geom)

  def stumble_contact(self, physics):
    """Name of a lower-leg geom (not a foot) touching the terrain now, or ''."""
    return self._touching(physics, self._is_stumble_geom)

  def _touching(self, physics, is_part):
    ncon = physics.data.ncon
    if not ncon:
      return ""
    geom = termination.touching(physics.data.contact.geom[:ncon], is_part, self._is_terrain)
    if geom is None:
      return ""
    return physics.model.id2name(geom, "geom") or f"geom {geom}"

  def get_reward(self, physics):
    return self._reward

  def get_discount(self, physics):
    return 0.0 if self._fallen else 1.0

  def should_terminate_episode(self, physics):
    return self.end_reason is not None

  def mark_diverged(self):
    self._fallen, self.end_reason = True, "diverged"


MirrorMaps = collections.namedtuple("MirrorMaps", ["obs_perm", "obs_sign", "act_perm", "act_sign"])
