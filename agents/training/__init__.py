"""Training orchestration: the train loop as named steps, collection across worker processes (one batched
policy call per control step), checkpoints' writing and resuming, loggers and learning curves.

Light on purpose, like agents/: nothing is imported here."""
