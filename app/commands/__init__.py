"""Sub-commands of the ``digsite`` CLI, one module each."""
