"""Benchmark toolkit for visual object tracking in the dark: registries, runner, evaluation, CLI."""

__version__ = "0.1.0"
