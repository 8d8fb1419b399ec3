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
from cassie_suite.tasks import options as options_lib
from cassie_suite.tasks import privileged
from cassie_suite.tasks import rewards
from cassie_suite.tasks import termination
from cassie_suite.walkers import cassie as cassie_lib
from cassie_suite.walkers import mirror

CONTROL_TIMESTEP = options_lib.CONTROL_TIMESTEP    # 50 Hz policy
PHYSICS_TIMESTEP = 0.0005  # 2 kHz PD and physics: 40 sub-steps per control step
TRAINING_EPISODE_STEPS = options_lib.TRAINING_EPISODE_STEPS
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


class Walking(composer.Task):
  """Cassie walks on an arena, following (vx, vy, turn) commands."""

  def __init__(self, walker, arena, options=None, **fields):
    """Args:
      walker: a `Cassie`.
      arena: a `TerrainArena`.
      options: a `WalkingOptions` (the study's task if None); or its fields
        as keyword arguments instead.
    """
    if options is None:
      options = options_lib.WalkingOptions(**fields)
    elif fields:
      raise TypeError("give a WalkingOptions or its fields, not both")
    self._options = options
    self._walker = walker
    self._arena = arena
    self._arena.add_free_entity(walker)
    self._commands = commands_lib.CommandSampler(options.command_ranges, fixed=options.command)
    self._clock = clock_lib.Clock()
    self._time_limit_steps = int(options.time_limit_steps)
    self._difficulty = options_lib.difficulty_sampler(options.difficulty)
    self._episodes_begun = 0
    self._end_after_crossing = (None if options.end_after_crossing is None
                                else int(round(options.end_after_crossing / CONTROL_TIMESTEP)))
    self._visual_actions = options.visual_actions
    self._start = options.start
    self._approach = options.approach
    self._min_reward = options.min_reward
    self._max_swing_force = options.max_swing_force
    self._assistance = assistance_lib.Assistance.from_spec(options.assistance)
    self._deadbands = rewards.Deadbands.from_dict(options.deadbands)
    self._reward_terms = rewards.with_kernels(options.reward_kernels)
    self._velocity_window = options.velocity_window
    self._stand_gait = options.stand_gait
    self._slow_down_free = options.slow_down_free
    self.set_timesteps(control_timestep=CONTROL_TIMESTEP, physics_timestep=PHYSICS_TIMESTEP)
    self._enable_observables(options)
    self._reset_episode_state()

  def _enable_observables(self, options):
    self._walker.observables.robot_state.enabled = True
    self._walker.observables.heading_frame_velocity.enabled = options.observe_velocity
    self._task_observables = collections.OrderedDict([
        ("command", observable.Generic(lambda physics: self._commands.command.copy())),
        ("gait", observable.Generic(lambda physics: self._clock.gait_observation())),
        ("clock", observable.Generic(lambda physics: self._clock.observation())),
    ])
    if options.height_map:
      self._task_observables["height_map"] = observable.Generic(self._height_map)
    if options.privileged_observations:
      # Last, so that the actor's inputs are a prefix of the flat observation.
      self._task_observables[privileged.NAME] = observable.Generic(self._privileged)
    for obs in self._task_observables.values():
      obs.enabled = True

  @property
  def options(self):
    """The task's `WalkingOptions`."""
    return self._options

  def curriculum_state(self):
    """What a resumed training run needs to carry this task's difficulty
    curriculum on exactly, as JSON: the level, and the outcome so far of the
    episode under way ([crossed, fallen]), which the next reset records; None
    without a curriculum."""
    if not hasattr(self._difficulty, "record"):
      return None
    pending = [bool(self.crossed), bool(self._fallen)] if self._episodes_begun else None
    return {"level": float(self._difficulty.level), "pending": pending}

  def restore_curriculum(self, state):
    """Puts back a `curriculum_state` (None: nothing to restore)."""
    if state is None:
      return
    if not hasattr(self._difficulty, "record"):
      raise ValueError("a curriculum state was given to a task without a difficulty curriculum")
    self._difficulty.level = arena_base.check_difficulty(state["level"])
    if state["pending"] is not None:
      self._episodes_begun = max(self._episodes_begun, 1)
      self.crossed, self._fallen = (bool(v) for v in state["pending"])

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
    self._crossed_at_step = None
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
             "gait": 4, "clock": 4, "height_map": int(np.prod(height_map_lib.SHAPE)),
             privileged.NAME: privileged.SIZE}
    return [(name, sizes[name]) for name, obs in self.observables.items()
            if obs.enabled and name in sizes]

  def _height_map(self, physics):
    pelvis = self._walker.pelvis_position(physics)
    yaw = self._walker.pelvis_yaw(physics)
    return height_map_lib.height_map(self._arena, pelvis[:2], yaw, pelvis[2]).ravel()

  def _privileged(self, physics):
    feet = cassie_lib.unpack_sensors(self._walker.sensor_block(physics))["foot_pos"]
    return privileged.observation(self._arena.geometry, self._arena.difficulty,
                                  self._walker.pelvis_position(physics), feet,
                                  self._arena.height_at)

  def mirror_maps(self):
    """Signed permutations that mirror the flattened observation and the action."""
    parts = {
        "walker/robot_state": mirror.robot_state_mirror(),
        "walker/heading_frame_velocity": mirror.velocity_mirror(),
        "command": ([0, 1, 2], [1, -1, -1]),
        # gait: [r_L, r_R, s_L, s_R], where the left leg is the clock's
        # reference (s_L = 0) and s_R = 0.5 + phase offset. Mirrored, the
        # right leg becomes the reference, so the new right shift is
        # s_L - s_R = 1 - s_R (mod 1): the ratios swap, s_L stays 0, and s_R
        # maps to 1 - s_R (an affine term, `gait_offset` below). Swapping the
        # shifts as well would feed s_L = 0.5, a value no episode shows.
        "gait": ([1, 0, 2, 3], [1, 1, 1, -1]),
        # clock: [sin L, cos L, sin R, cos R] of each leg's actual phase.
        "clock": ([2, 3, 0, 1], [1, 1, 1, 1]),
    }
    across, along = height_map_lib.SHAPE  # axis 0 runs right to left: flip it
    parts["height_map"] = (np.arange(across * along).reshape(across, along)[::-1].ravel(),
                           np.ones(across * along))
    parts[privileged.NAME] = privileged.mirror()
    layout = self.observation_layout()
    obs_perm, obs_sign = mirror.concatenate([parts[n] for n, _ in layout])
    gait_offset = {"gait": np.array([0.0, 0.0, 0.0, 1.0])}
    obs_offset = np.concatenate([gait_offset.get(n, np.zeros(size)) for n, size in layout])
    act = [mirror.action_mirror()]
    if self._visual_actions:
      # Clock speed stays. The phase offset phi sets s_R = 0.5 + phi; by the
      # gait map above the mirrored offset is 1 - s_R - 0.5 = -phi.
      act.append(([0, 1], [1, -1]))
    act_perm, act_sign = mirror.concatenate(act)
    return MirrorMaps(obs_perm, obs_sign, act_perm, act_sign, obs_offset)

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
    if self._episodes_begun and hasattr(self._difficulty, "record"):
      # A curriculum moves with the episode that has just ended.
      self._difficulty.record(self.crossed, self._fallen, random_state)
    self._episodes_begun += 1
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
      if self.crossed:
        self._crossed_at_step = self._step_count
    if not self._fallen and self._step_count >= self._time_limit_steps:
      self.end_reason = "time_limit"
    elif (not self._fallen and self._crossed_at_step is not None
          and self._end_after_crossing is not None
          and self._step_count - self._crossed_at_step >= self._end_after_crossing):
      self.end_reason = "crossed"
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


# The mirrored flat observation is obs[obs_perm] * obs_sign + obs_offset.
MirrorMaps = collections.namedtuple("MirrorMaps", ["obs_perm", "obs_sign", "act_perm", "act_sign",
                                                   "obs_offset"])
