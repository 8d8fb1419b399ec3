"""Infant-style test procedures for Cassie controllers.

Modules, in the order data flows through them:
  procedures  the study's procedures as data, and each trial's seed.
  geometry    the protocols' read-only view of an apparatus arena's geometry.
  trial       one viewer-free trial: controller + scene -> record, footfalls.
  footfalls   touchdown / lift-off events from foot contact forces.
  outcomes    success, fall and time-out, defined once.
  measures    the study's measures, defined once.
  tables      the tidy CSV files (columns, crash-safe appends, reading).
  run         `python -m protocols.run`: parallel, resumable trials.
  figure      `python -m protocols.figure`: the study's 4 x 4 figure.
  styles      each controller's colour, line style and marker, for every figure.
  controllers naming, checksumming and loading the controllers under test.
  manifest    manifest.json: definitions, versions, checksums, runs.
  retire      `python -m protocols.retire`: a reshipped controller's old rows set aside.
  pack        `python -m protocols.pack`: footfalls.csv as one file per controller.
  fake_world  a physics-free stand-in scene, for tests and dry runs.
Beyond the study:
  staircase   the infant labs' up-down staircase (`run --procedure staircase`).
  quest       QUEST+ by the questplus package (`run --procedure quest`).
  psychometric  affordance functions: threshold, slope, lapse, bootstrap.
  analyze     `python -m protocols.analyze`: thresholds.csv and its plot.
  adjustment  `python -m protocols.adjustment`: how much each controller slows and
              shortens its step before the band its base fails (adjustment.csv).
  trajectory  `python -m protocols.trajectory`: staircase thresholds over training snapshots.
  replay      `python -m protocols.replay`: a recorded trial again, checked, filmed.
  film        the side camera, video and filmstrip of a replay.
  carpet      `python -m protocols.carpet`: gait carpets from footfalls.csv.
"""
