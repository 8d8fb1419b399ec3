"""Running trials: procedures as data, one trial, its outcome and measures, the tidy tables and manifest,
the sweep over levels, the adaptive procedures (staircase, QUEST+) and the executor that runs them."""
