"""cassie_suite: the world. The Cassie walker, terrain arenas and walking tasks."""
from cassie_suite.suite import ALL_TASKS, load

__all__ = ["ALL_TASKS", "load"]
