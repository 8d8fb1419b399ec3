"""Analysis from the tidy tables alone: affordance functions, prospective adjustment, developmental
trajectories and the study's 4 x 4 figure."""
