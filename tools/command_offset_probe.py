"""The command offset a residual asks for along episodes of its task.

  python tools/command_offset_probe.py runs/v_slopes_off visual_single_slopes \
      --difficulty 0.5 [--episodes 3] [--every 25]

For a residual trained with `--command-offset`: runs deterministic episodes
of the task at one difficulty (starts 3.0-3.5 m before the edge, centred)
and prints, per episode, its length, the pelvis's forward travel and the
mean offset (m/s) over each block of `--every` control steps, so that one
can see whether the residual brakes or launches the base, and where.
Nothing is written.
"""
import argparse
import os

os.environ.setdefault('MUJOCO_GL', 'disable')


def offsets_along_episode(controller, env):
  """(offsets per step, pelvis x per step) of one deterministic episode."""
  import numpy as np  # pylint: disable=import-outside-toplevel
  offset = controller.command_offset
  inner_act = controller.residual.act
  offsets, xs = [], []

  def act(timestep):
    action = inner_act(timestep)
    offsets.append(float(offset.offset(np.float32(action[-1]), np)))
    return action

  controller.residual.act = act
  try:
    timestep = env.reset()
    controller.reset()
    while not timestep.last():
      timestep = env.step(controller.act(timestep))
      xs.append(float(env.physics.data.qpos[0]))
  finally:
    controller.residual.act = inner_act
  return offsets, xs


def main(argv=None):
  parser = argparse.ArgumentParser(prog='python tools/command_offset_probe.py',
                                   description=__doc__.splitlines()[0])
  parser.add_argument('controller', help='a residual run, checkpoint or controller directory')
  parser.add_argument('task', help='e.g. visual_single_slopes')
  parser.add_argument('--difficulty', type=float, default=0.5)
  parser.add_argument('--episodes', type=int, default=3)
  parser.add_argument('--every', type=int, default=25, help='control steps per printed mean')
  parser.add_argument('--seed', type=int, default=100)
  args = parser.parse_args(argv)
  # pylint: disable=import-outside-toplevel
  import numpy as np
  import agents
  import cassie_suite
  controller = agents.load_controller(args.controller)
  if getattr(controller, 'command_offset', None) is None:
    parser.error(f'{args.controller} is not a residual with a command offset')
  for episode in range(args.episodes):
    env = cassie_suite.load(args.task, seed=args.seed + episode,
                            difficulty=[args.difficulty, args.difficulty],
                            approach={'distance': [3.0, 3.5], 'lateral': [0.0, 0.0]})
    offsets, xs = offsets_along_episode(controller, env)
    env.close()
    means = [np.mean(offsets[i:i + args.every]) for i in range(0, len(offsets), args.every)]
    print(f'episode {episode}: {len(offsets)} steps, x {xs[0]:.2f} -> {xs[-1]:.2f} m; '
          f'offset per {args.every} steps (m/s): ' + ' '.join(f'{m:+.2f}' for m in means))
  return 0


if __name__ == '__main__':
  raise SystemExit(main())
