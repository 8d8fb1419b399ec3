"""Imports the public framework's pretrained Cassie policy as a controller of ours.

  python tools/import_framework_policy.py ACTOR.pt controllers/framework_blind \
      [--critic CRITIC.pt] [--source-repo osudrl/roadrunner --source-commit SHA \
       --source-path pretrained_models/...] [--license LICENSE]

Reads the torch checkpoints with `weights_only=True` (plain tensors only, no
classes unpickled; torch is needed by this tool alone: `pip install -e
".[import]"`) and writes into the directory:
  network.npz      an ordinary checkpoint of ours (npz + JSON metadata): the
                   actor, and the critic if given, as our Haiku LSTM with its
                   own 44 inputs, no input normalisation; the source
                   repository, commit, path, sha256 and licence in metadata
  controller.json  the composition: this network behind the input adapter
                   from our blind observation, and the action offset
  LICENSE          the source's licence notice (MIT)
  fixture.npz      inputs of one episode in our world and the torch
                   outputs for them, replayed without torch by the tests
"""

import argparse
import hashlib
import os
import shutil
import sys

import numpy as np

os.environ.setdefault('MUJOCO_GL', 'disable')

# The adapter from cassie_suite's blind observation to the framework's 44
# inputs (facts of the framework's LocomotionClockEnv, checked in our world):
# robot state as it is, the command, the left swing ratio and 1 minus it,
# the two period shifts, sin/cos of the left leg's clock phase.
BLIND_LAYOUT = [['walker/robot_state', 35], ['command', 3], ['gait', 4], ['clock', 4]]
FRAMEWORK_INPUTS = [
    {'observation': 'walker/robot_state', 'start': 0, 'stop': 35},
    {'observation': 'command', 'start': 0, 'stop': 3},
    {'observation': 'gait', 'start': 0, 'stop': 1},
    {'observation': 'gait', 'start': 0, 'stop': 1, 'scale': -1.0, 'offset': 1.0},
    {'observation': 'gait', 'start': 2, 'stop': 4},
    {'observation': 'clock', 'start': 0, 'stop': 2},
]
# Its PD targets are output + [0.0045, 0, 0.4973, -1.1997, -1.5968] on both
# legs; ours are action + STANDING_OFFSET, whose right hip roll is -0.0045.
FRAMEWORK_NEUTRAL = np.array([0.0045, 0.0, 0.4973, -1.1997, -1.5968] * 2)

DEFAULT_SOURCE = {
    'repository': 'osudrl/roadrunner',
    'commit': '55a092eb326f18606d61ed69c6120ae78bb9596d',
    'path': 'pretrained_models/LocomotionClockEnv/cassie-LocomotionClockEnv/11-06-18-08/',
    'licence': 'MIT, Copyright (c) 2024 Oregon State University Dynamic Robotics Laboratory',
}
FIXTURE_STEPS = 120


def sha256_of(path):
  digest = hashlib.sha256()
  with open(path, 'rb') as f:
    for block in iter(lambda: f.read(1 << 20), b''):
      digest.update(block)
  return digest.hexdigest()


def _read_torch(path):
  import torch  # pylint: disable=import-outside-toplevel
  data = torch.load(path, map_location='cpu', weights_only=True)
  state = {k: v.detach().numpy().astype(np.float32)
           for k, v in data['model_state_dict'].items()}
  info = {k: (v.item() if hasattr(v, 'item') and getattr(v, 'numel', lambda: 2)() == 1
              else v) for k, v in data.items() if k != 'model_state_dict'}
  return data, state, info


def _check_no_normalisation(info, path):
  # A Welford count of 1 means the framework never updated its statistics:
  # its inputs went into the network raw.
  n = info.get('welford_state_n')
  if n not in (None, 1):
    raise SystemExit(f'{path}: input normaliser with n={n}; this tool imports '
                     'only networks that take raw inputs')


def _torch_actor(data):
  """The framework's LSTMActor as torch modules (its LSTM and its 'means' head)."""
  import torch  # pylint: disable=import-outside-toplevel
  state = data['model_state_dict']
  layers = list(data['layers'])
  lstm = torch.nn.LSTM(int(data['obs_dim']), layers[0], num_layers=len(layers))
  head = torch.nn.Linear(layers[-1], int(data['action_dim']))
  lstm.load_state_dict({k[len('lstm.'):]: v for k, v in state.items() if k.startswith('lstm.')})
  head.load_state_dict({k[len('means.'):]: v for k, v in state.items() if k.startswith('means.')})
  return lstm, head


def _torch_outputs(data, inputs):
  """Runs the torch actor over `inputs` [T, 44]; returns [T, 10]."""
  import torch  # pylint: disable=import-outside-toplevel
  lstm, head = _torch_actor(data)
  with torch.no_grad():
    out, _ = lstm(torch.as_tensor(inputs, dtype=torch.float32)[:, None])
    return head(out[:, 0]).numpy().astype(np.float64)


def _episode_inputs(data, adapter, action_offset, steps):
  """Our world driven by the torch actor step by step: its inputs [T, 44]."""
  import torch  # pylint: disable=import-outside-toplevel
  import cassie_suite  # pylint: disable=import-outside-toplevel
  lstm, head = _torch_actor(data)
  env = cassie_suite.load('blind', command=(0.8, 0.0, 0.0), seed=0)
  timestep, hidden, inputs = env.reset(), None, []
  for _ in range(steps):
    x = adapter.apply(timestep.observation)
    inputs.append(x)
    with torch.no_grad():
      out, hidden = lstm(torch.as_tensor(x, dtype=torch.float32)[None, None], hidden)
      action = head(out[0, 0]).numpy().astype(np.float64) + action_offset
    timestep = env.step(action)
    if timestep.last():
      break
  return np.array(inputs)


def main(argv=None):
  parser = argparse.ArgumentParser(prog='python tools/import_framework_policy.py',
                                   description=__doc__.splitlines()[0])
  parser.add_argument('actor', help="the framework's actor.pt")
  parser.add_argument('out', help='controller directory to write')
  parser.add_argument('--critic', default=None, help="its critic.pt (imported beside the actor)")
  parser.add_argument('--license', default=None,
                      help='the licence file to copy (default: LICENSE beside ACTOR.pt)')
  parser.add_argument('--source-repo', default=DEFAULT_SOURCE['repository'])
  parser.add_argument('--source-commit', default=DEFAULT_SOURCE['commit'])
  parser.add_argument('--source-path', default=DEFAULT_SOURCE['path'])
  parser.add_argument('--samples', type=float, default=3e8,
                      help='samples the source was trained on (its experiment.info)')
  args = parser.parse_args(argv)

  # pylint: disable=import-outside-toplevel
  from agents.controllers import checkpoint, composition, imported
  from agents.ppo import config as config_lib

  data, actor_state, info = _read_torch(args.actor)
  _check_no_normalisation(info, args.actor)
  if info.get('model_class_name') != 'LSTMActor' or info.get('bounded'):
    raise SystemExit(f'{args.actor}: {info.get("model_class_name")} (bounded='
                     f'{info.get("bounded")}); expected an unbounded LSTMActor')
  layers = tuple(int(v) for v in data['layers'])
  obs_dim, action_dim = int(data['obs_dim']), int(data['action_dim'])
  params = {'actor': imported.torch_lstm_to_haiku(actor_state, 'means', 'mean')}
  sources = {'actor': {'file': os.path.basename(args.actor), 'sha256': sha256_of(args.actor)}}
  if args.critic:
    _, critic_state, critic_info = _read_torch(args.critic)
    _check_no_normalisation(critic_info, args.critic)
    params['critic'] = imported.torch_lstm_to_haiku(
        critic_state, 'critic_last_layer', 'value')
    sources['critic'] = {'file': os.path.basename(args.critic),
                         'sha256': sha256_of(args.critic)}
  else:
    # Our checkpoints hold a critic; a zero one stands in (value 0).
    from agents.ppo import networks as networks_lib
    import jax
    template = networks_lib.make_networks(obs_dim, action_dim, config_lib.PPOConfig(
        hidden_sizes=layers, critic_hidden_sizes=layers)).init(jax.random.PRNGKey(0))
    params['critic'] = jax.tree.map(lambda v: np.zeros(np.shape(v), np.float32),
                                    template['critic'])
  config = config_lib.PPOConfig(
      hidden_sizes=layers, critic_hidden_sizes=layers, normalize_observations=False,
      # Raw inputs: no clip may cut a joint velocity.
      observation_clip=1e9, init_std=float(info.get('std', 0.13)))
  config.validate()
  source = {'repository': args.source_repo, 'commit': args.source_commit,
            'path': args.source_path, 'files': sources,
            'licence': DEFAULT_SOURCE['licence'], 'samples': int(args.samples)}
  os.makedirs(args.out, exist_ok=True)
  network_path = os.path.join(args.out, 'network.npz')
  tree = {'params': params,
          'normalizer': {'count': np.asarray(0.0), 'mean': np.zeros(obs_dim),
                         'm2': np.zeros(obs_dim)}}
  checkpoint.save(network_path, tree, {
      'task': 'framework:LocomotionClockEnv', 'config': config.to_dict(),
      'observation_size': obs_dim, 'action_size': action_dim,
      'observation_layout': [['framework_inputs', obs_dim]],
      'samples': int(args.samples), 'total_samples': int(args.samples),
      'source': source})

  import cassie_suite.walkers.cassie as cassie_lib
  action_offset = FRAMEWORK_NEUTRAL - cassie_lib.STANDING_OFFSET
  adapter = imported.InputAdapter.from_dict({'inputs': FRAMEWORK_INPUTS})
  licence = args.license or os.path.join(os.path.dirname(os.path.abspath(args.actor)), 'LICENSE')
  shutil.copyfile(licence, os.path.join(args.out, 'LICENSE'))
  spec = {
      'name': os.path.basename(os.path.normpath(args.out)),
      'description': ("the public framework's pretrained blind walking policy "
                      f'({args.source_repo}), imported: LSTM {layers}, '
                      f'{int(args.samples):.3g} samples'),
      'licence': 'LICENSE',
      'root': {'kind': 'imported', 'file': 'network.npz',
               'observation_layout': BLIND_LAYOUT, 'adapter': adapter.to_dict(),
               'action_offset': [round(float(v), 6) for v in action_offset]},
  }
  composition.write_spec(args.out, spec)

  inputs = _episode_inputs(data, adapter, action_offset, FIXTURE_STEPS)
  # The same inputs again after a reset: a fixture also checks the zero state.
  outputs = _torch_outputs(data, inputs)
  np.savez(os.path.join(args.out, 'fixture.npz'), inputs=inputs.astype(np.float32),
           outputs=outputs.astype(np.float32))
  print(f'wrote {args.out}: network.npz ({obs_dim} inputs, LSTM {layers}, '
        f'{action_dim} actions), controller.json, LICENSE, fixture.npz '
        f'({len(inputs)} steps)')
  return 0


if __name__ == '__main__':
  sys.exit(main())
