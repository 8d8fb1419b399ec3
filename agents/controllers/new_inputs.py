"""Starting a network on an observation with inputs its source never saw.

A curriculum stage may add an observation (e.g. the pelvis velocity) to a
trained policy. The source's weights are kept row for row under the
observation names they were trained on, and every new input gets zero
weights (in the parameters and in Adam's moments), so the widened network
computes exactly what its source did until training gives the new inputs a
use. The new inputs' running statistics start at mean 0 and variance 1,
weighted like the source's count: they are passed on nearly unscaled, as
a normaliser merging a few more batches into millions of samples would.
"""

from typing import Sequence

import numpy as np

from agents.controllers import checkpoint


def _rows(source_layout, target_layout, source: str) -> np.ndarray:
  """Where each of the source's observation values sits in the target's."""
  offsets, start = {}, 0
  for name, size in target_layout:
    offsets[name] = (start, int(size))
    start += int(size)
  rows, last = [], -1
  for name, size in source_layout:
    if name not in offsets or offsets[name][1] != int(size):
      raise checkpoint.CheckpointError(
          f'{source}: its observation {name!r} ({size} values) is not in '
          f'this run\'s observation {[list(x) for x in target_layout]}; a '
          'stage can add observations, not drop or resize them')
    if offsets[name][0] < last:
      raise checkpoint.CheckpointError(
          f'{source}: this run\'s observation reorders its source\'s '
          f'{[n for n, _ in source_layout]}')
    last = offsets[name][0]
    rows.extend(range(offsets[name][0], offsets[name][0] + int(size)))
  return np.asarray(rows, int)


def added_names(source_layout, target_layout) -> list:
  """Observation names the target has and the source does not."""
  source_names = {name for name, _ in source_layout}
  return [name for name, _ in target_layout if name not in source_names]


def widen(flat: dict, template: dict, source_layout: Sequence,
          target_layout: Sequence, source: str = 'checkpoint') -> dict:
  """`flat` (checkpoint arrays by path) made to fit `template` (the same
  paths, for the target observation).

  Arrays of the same shape are kept. The normaliser's mean and m2 widen to
  the target size; every other array whose first axis is the observation
  followed by anything (an LSTM's or an MLP's first weight matrix, and its
  Adam moments) gets zero rows for the new inputs. Anything else that
  differs is left for `checkpoint.unflatten_like` to refuse by name.
  """
  rows = _rows(source_layout, target_layout, source)
  old_size = len(rows)
  new_size = sum(int(size) for _, size in target_layout)
  count = float(flat.get('normalizer/count', 0.0))
  out = {}
  for key, array in flat.items():
    want = template.get(key)
    if want is None or array.shape == np.shape(want):
      out[key] = array
      continue
    want_shape = np.shape(want)
    if key == 'normalizer/mean' and array.shape == (old_size,):
      widened = np.zeros(want_shape, array.dtype)
    elif key == 'normalizer/m2' and array.shape == (old_size,):
      widened = np.full(want_shape, count, array.dtype)  # variance 1
    elif (array.ndim >= 1 and len(want_shape) == array.ndim
          and want_shape[1:] == array.shape[1:]
          and want_shape[0] - array.shape[0] == new_size - old_size
          and array.shape[0] >= old_size):
      widened = np.zeros(want_shape, array.dtype)
      widened[new_size:] = array[old_size:]  # e.g. the LSTM's hidden rows
    else:
      out[key] = array
      continue
    widened[rows] = array[:old_size]
    out[key] = widened
  return out


def widen_checkpoint(source: str, target: str, layout: Sequence,
                     task_options: dict) -> list:
  """Writes checkpoint `source` again at `target`, for the observation
  `layout`: its network acts as before, with zero weights on the inputs it
  lacks. Its recorded task overrides gain `task_options` (the interface
  options that make the task show those inputs). Returns the added names.
  """
  from agents.ppo import agent as agent_lib  # pylint: disable=g-import-not-at-top
  from agents.ppo import config as config_lib  # pylint: disable=g-import-not-at-top
  flat, metadata = checkpoint.load(source)
  source_layout = metadata.get('observation_layout')
  if not source_layout:
    raise checkpoint.CheckpointError(f'{source}: no observation_layout in its metadata')
  layout = [(name, int(size)) for name, size in layout]
  size = sum(s for _, s in layout)
  learner = agent_lib.make_agent(config_lib.PPOConfig.from_dict(metadata['config']), size,
                                 int(metadata['action_size']), 0).learner
  template = learner.save()
  widened = widen(flat, checkpoint.flatten_tree(template), source_layout, layout, source)
  tree = checkpoint.unflatten_like(
      template, {k: v for k, v in widened.items() if k.split('/')[0] in template},
      source=source)
  added = added_names(source_layout, layout)
  metadata = dict(metadata, observation_layout=[list(x) for x in layout],
                  observation_size=size,
                  task_overrides={**(metadata.get('task_overrides') or {}), **task_options},
                  widened_from={'sha256': checkpoint.file_sha256(source),
                                'added_inputs': added})
  for key in ('format_version', 'code_version', 'date'):
    metadata.pop(key, None)  # `save` writes them anew
  checkpoint.save(target, tree, metadata)
  return added
