"""A composer.Environment whose control step runs its sub-steps inside MuJoCo.

composer's step loops over the physics sub-steps in Python, calling hooks
and a state check around every mj_step, and its observation updater keeps a
per-sub-step schedule: at 40 sub-steps per 50 Hz control step that costs a
large fraction of the physics itself. Our tasks and entities use no
sub-step hooks (the PD runs in MuJoCo) and every observable is read once
per control step, so one `mj_step(model, data, 40)` and one read of each
observable give the same trajectory and observations at almost bare speed.
"""
import collections

import dm_env
import mujoco
import numpy as np
from dm_control import composer
from dm_control.rl import control
from dm_env import specs


class ControlStepObservations:
  """Reads each enabled observable once per control step.

  Stands in for composer's `observation.Updater` (same methods), valid for
  observables with composer's defaults: no delay, no corruptor, no
  aggregator, a buffer of one, updated every step. Anything else is refused.
  """

  def __init__(self, observables):
    self._observables = observables
    self._callables = None

  def reset(self, physics, random_state):
    self._callables = collections.OrderedDict()
    for name, obs in self._observables.items():
      if not obs.enabled:
        continue
      if (obs.corruptor is not None or obs.aggregator is not None
          or obs.delay not in (None, 0) or obs.buffer_size not in (None, 1)
          or obs.update_interval not in (None, 1)):
        raise ValueError(f"observable {name!r} needs composer's full observation updater")
      self._callables[name] = obs.observation_callable(physics, random_state)

  def prepare_for_next_control_step(self):
    pass

  def update(self):
    pass

  def get_observation(self):
    return collections.OrderedDict(
        (name, np.asarray(read(), dtype=np.float64)) for name, read in self._callables.items())

  def observation_spec(self):
    return collections.OrderedDict(
        (name, specs.Array(shape=value.shape, dtype=value.dtype, name=name))
        for name, value in self.get_observation().items())


class Environment(composer.Environment):
  """composer.Environment with a single MuJoCo call per control step."""

  def __init__(self, task, **kwargs):
    kwargs.setdefault("raise_exception_on_physics_error", False)
    # Terrain changes per episode edit the compiled model in place.
    kwargs.setdefault("recompile_mjcf_every_episode", False)
    super().__init__(task, **kwargs)
    for hook in ("before_substep", "after_substep"):
      if getattr(self._hooks, "_" + hook).entity_hooks or type(task).__dict__.get(hook):
        raise ValueError(f"{type(task).__name__} uses {hook} hooks; the fast step cannot run them.")

  def curriculum_state(self):
    """The task's difficulty curriculum as a resumed run needs it, or None."""
    state = getattr(self._task, "curriculum_state", None)
    return state() if callable(state) else None

  def restore_curriculum(self, state):
    if state is not None:
      self._task.restore_curriculum(state)

  def _make_observation_updater(self):
    return ControlStepObservations(self._task.observables)

  def _recompile_physics_and_update_observables(self):
    super()._recompile_physics_and_update_observables()
    # One plain mj_step(model, data, n): positions are at the new time,
    # while sensors and contacts are those of the last sub-step's start
    # (0.5 ms earlier). dm_control's legacy step would add an mj_step1 and
    # an mj_step2 per control step to refresh them.
    self._physics.legacy_step = False
    self._sensors_off = (self._physics.model.opt.disableflags
                         | mujoco.mjtDisableBit.mjDSBL_SENSOR)

  def _step_physics(self):
    """n sub-steps with sensors off, then the sensors once, at the last one.

    MuJoCo would evaluate every sensor at every sub-step (the foot contact
    and acceleration sensors need an extra pass over the bodies each time);
    the task reads them once per control step.
    """
    model, data = self._physics.model.ptr, self._physics.data.ptr
    flags = model.opt.disableflags
    model.opt.disableflags = self._sensors_off
    try:
      self._physics.step(self._n_sub_steps)
    finally:
      model.opt.disableflags = flags
    mujoco.mj_sensorPos(model, data)
    mujoco.mj_sensorVel(model, data)
    mujoco.mj_sensorAcc(model, data)

  def step(self, action):
    if self._reset_next_step:
      self._reset_next_step = False
      return self.reset()

    self._hooks.before_step(self._physics_proxy, action, self._random_state)
    try:
      self._step_physics()
      diverged = False
    except control.PhysicsError:
      diverged = True

    if diverged:
      self._task.mark_diverged()
      reward, discount, terminating = 0.0, 0.0, True
    else:
      self._hooks.after_step(self._physics_proxy, self._random_state)
      reward = self._task.get_reward(self._physics_proxy)
      discount = self._task.get_discount(self._physics_proxy)
      terminating = (self._task.should_terminate_episode(self._physics_proxy)
                     or self._physics.time() >= self._time_limit)
    obs = self._observation_updater.get_observation()
    if not terminating:
      return dm_env.TimeStep(dm_env.StepType.MID, reward, discount, obs)
    self._reset_next_step = True
    return dm_env.TimeStep(dm_env.StepType.LAST, reward, discount, obs)
