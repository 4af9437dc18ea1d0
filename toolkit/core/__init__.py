"""Floor 1, the core every other floor stands on: errors, the plug-in registry, file I/O, the cache,
weights loading and where the reference data lives. It imports nothing else of the project."""
