"""A composer.Environment whose control step runs its sub-steps inside MuJoCo.

composer's step loops over the physics sub-steps in Python, calling hooks
and a state check around every mj_step: at 40 sub-steps per 50 Hz control
step that costs a large fraction of the physics itself. Our tasks and
entities use no sub-step hooks (the PD runs in MuJoCo), so one
`mj_step(model, data, 40)` gives the same trajectory at almost bare speed.
"""
import dm_env
from dm_control import composer
from dm_control.rl import control


class Environment(composer.Environment):
  """composer.Environment with a single MuJoCo call per control step."""

  def __init__(self, task, **kwargs):
    kwargs.setdefault("raise_exception_on_physics_error", False)
    kwargs.setdefault("strip_singleton_obs_buffer_dim", True)
    # Terrain changes per episode edit the compiled model in place.
    kwargs.setdefault("recompile_mjcf_every_episode", False)
    super().__init__(task, **kwargs)
    for hook in ("before_substep", "after_substep"):
      if getattr(self._hooks, "_" + hook).entity_hooks or type(task).__dict__.get(hook):
        raise ValueError(f"{type(task).__name__} uses {hook} hooks; the fast step cannot run them.")

  def _recompile_physics_and_update_observables(self):
    super()._recompile_physics_and_update_observables()
    # One plain mj_step(model, data, n): positions are at the new time,
    # while sensors and contacts are those of the last sub-step's start
    # (0.5 ms earlier). dm_control's legacy step would add an mj_step1 and
    # an mj_step2 per control step to refresh them.
    self._physics.legacy_step = False

  def step(self, action):
    if self._reset_next_step:
      self._reset_next_step = False
      return self.reset()

    self._hooks.before_step(self._physics_proxy, action, self._random_state)
    self._observation_updater.prepare_for_next_control_step()
    try:
      self._physics.step(self._n_sub_steps)
      diverged = False
    except control.PhysicsError:
      diverged = True
    # The updater counts physics steps. Our observables keep composer's
    # defaults (buffer 1, update every step), which it schedules only at the
    # control step's last sub-step, so advancing its counter over the first
    # n - 1 sub-steps is what n - 1 calls of update() would do.
    self._observation_updater._step_counter += self._n_sub_steps - 1

    if diverged:
      self._task.mark_diverged()
      reward, discount, terminating = 0.0, 0.0, True
    else:
      self._hooks.after_step(self._physics_proxy, self._random_state)
      reward = self._task.get_reward(self._physics_proxy)
      discount = self._task.get_discount(self._physics_proxy)
      terminating = (self._task.should_terminate_episode(self._physics_proxy)
                     or self._physics.time() >= self._time_limit)
    self._observation_updater.update()
    obs = self._observation_updater.get_observation()
    if not terminating:
      return dm_env.TimeStep(dm_env.StepType.MID, reward, discount, obs)
    self._reset_next_step = True
    return dm_env.TimeStep(dm_env.StepType.LAST, reward, discount, obs)
