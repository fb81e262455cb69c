"""The shipped worlds, missions, benches and camera files (installed as ``homing_configs``).

Nothing to import: ``companion.resources`` finds the files through importlib.resources.
"""
