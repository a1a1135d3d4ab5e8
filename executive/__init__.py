"""digsite's executive engine: the high-level task planner, tree compiler, runner and journal."""
