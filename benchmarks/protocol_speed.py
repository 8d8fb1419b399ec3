"""Protocol throughput: trials/s against the bare-physics bound, in one run.

  python benchmarks/protocol_speed.py [--procedure gaps] [--level 5] [--trials 10]
      [--controller scripted:zero] [--workers 2]

Runs `--trials` trials of one level in this process through protocols.trials.trial
(the world's scene: reset, controller, observation, judge, footfall and
measure bookkeeping), then replays the same trials from the same start
states twice more, timing only the stepping: through the environment alone
(env.step with the controller's first action held; a scripted controller's
actions are constant, so this is the same physics), and as bare MuJoCo on
the same compiled model (mj_step with 40 sub-steps per control step, the
PD targets the reset left in ctrl). Prints both rates, their ratio, and the
projected wall time of the full study (4 apparatus x 5050 trials per
controller) on `--workers` processes, assuming trials as long as the ones
measured and, separately, as long as a walker that crosses (STUDY_STEPS).
"""
import argparse
import time

import mujoco

from protocols.trials import controllers, procedures, trial

FULL_STUDY_TRIALS = 4 * 5050
# A walker that crosses: ~3.25 m + up to 1.5 m of obstacle + 1 m at 0.8 m/s.
STUDY_STEPS = 360


def _hours(seconds):
  return f"{seconds / 3600:.1f} h"


def main(argv=None):
  parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  parser.add_argument("--procedure", default="gaps", choices=procedures.NAMES)
  parser.add_argument("--level", type=int, default=5, help="level of the quick size (0..10)")
  parser.add_argument("--trials", type=int, default=10)
  parser.add_argument("--controller", default="scripted:zero")
  parser.add_argument("--workers", type=int, default=2)
  args = parser.parse_args(argv)

  procedure = procedures.get(args.procedure, "quick", trials=args.trials)
  (ref,) = controllers.resolve([args.controller])
  controller = controllers.load(ref)
  started = time.perf_counter()
  scene = trial.make_world_scene(procedure, args.level, controllers.task_name(controller))
  compile_s = time.perf_counter() - started

  started = time.perf_counter()
  results = [trial.run_trial(scene, controller, s, procedure, ref.name)
             for s in procedure.level_trials(args.level)]
  protocol_s = time.perf_counter() - started
  steps = sum(r.control_steps for r in results)

  # The same trials again, from the same start states, without the protocol:
  # once through the environment alone, once as bare MuJoCo steps.
  env, physics = scene.env, scene.env.physics
  model, data = physics.model.ptr, physics.data.ptr
  n_sub = int(round(scene.control_timestep / model.opt.timestep))
  env_s = bare_s = 0.0
  for result in results:
    scene.begin(result.spec)
    action = controller.act(None)
    started = time.perf_counter()
    for _ in range(result.control_steps):
      env.step(action)
    env_s += time.perf_counter() - started
    scene.begin(result.spec)
    started = time.perf_counter()
    for _ in range(result.control_steps):
      mujoco.mj_step(model, data, n_sub)
    bare_s += time.perf_counter() - started

  protocol_rate, env_rate, bare_rate = steps / protocol_s, steps / env_s, steps / bare_s
  mean_steps = steps / len(results)
  outcomes = sorted({r.ending.outcome for r in results})
  print(f"{args.procedure} level {args.level} (d = {procedure.difficulties[args.level]:.2f}), "
        f"{len(results)} trials of {ref.name}, outcomes {outcomes}, "
        f"{mean_steps:.0f} control steps per trial; model compile {compile_s:.2f} s")
  print(f"protocol: {len(results) / protocol_s:.2f} trials/s, {protocol_rate:.0f} control steps/s")
  print(f"bare mj_step x {n_sub}: {bare_rate:.0f} control steps/s "
        f"(= {bare_rate / mean_steps:.2f} trials/s of this length)")
  print(f"environment alone: {env_rate:.0f} control steps/s")
  print(f"ratio protocol / bare: {protocol_rate / bare_rate:.3f}; "
        f"environment / bare: {env_rate / bare_rate:.3f}")
  for label, per_trial in (("measured trials", mean_steps), ("crossing trials", STUDY_STEPS)):
    wall = FULL_STUDY_TRIALS * per_trial / (protocol_rate * args.workers)
    print(f"full study (4 x 5050 trials per controller) on {args.workers} workers, "
          f"{label} ({per_trial:.0f} steps): {_hours(wall)} per controller")
  return 0


if __name__ == "__main__":
  raise SystemExit(main())
