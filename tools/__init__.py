"""Command-line tools that are not part of the pipeline: the Jackal emulator."""
