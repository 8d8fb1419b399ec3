"""Infant-style test procedures for Cassie controllers.

Rooms, each with one job:
  trials/    running trials: the procedures as data and each trial's seed
             (procedures), one viewer-free trial (trial), the apparatus as the
             protocols see it (geometry), touchdowns (footfalls), success,
             fall, refusal and time-out (outcomes), the study's measures
             (measures), the tidy CSV files (tables), manifest.json (manifest),
             the controllers under test (controllers), the sweep over levels
             (sweep), the adaptive procedures (staircase, quest), the executor
             that runs chunks of trials locally or on Ray (executor), and a
             physics-free stand-in scene (fake_world).
  analysis/  from the tidy tables alone: affordance functions (psychometric,
             analyze), prospective adjustment (adjustment), developmental
             trajectories over snapshots (trajectory), the study's 4 x 4
             figure (figure) and every figure's colours (styles).
  watching/  a recorded trial again (replay), its film (film), gait carpets
             (carpet).
  storage/   upkeep of results directories (pack, retire, history).

The commands users type stay here as thin entry points: `python -m
protocols.run` (its own code: which controllers, the arguments), `.analyze`,
`.adjustment`, `.trajectory`, `.figure`, `.replay`, `.carpet`, `.pack` and
`.retire`, each running its room's module.

Where a new thing goes: a new obstacle's procedure in trials/procedures.py
(its arena in cassie_suite/arenas/); a new controller kind in
agents/controllers/; a new analysis in analysis/ (with an entry point here if
users call it); a new way to run trials beside the local processes and Ray
in agents/executor.py, which trials/executor.py hands its chunks to.
"""
import os

# The checkout (or installed tree) that holds protocols/: where the shipped
# controllers and the git history are looked for.
CHECKOUT_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
