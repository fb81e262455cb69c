"""Lockstep simulation: :mod:`.world` (world files), :mod:`.vehicle` (dynamics),
:mod:`.truth`, :mod:`.metrics`, :mod:`.scenarios` (random worlds and starts),
:mod:`.laws` (field presets for experiments), :mod:`.engine` (``run_episode``)
and :mod:`.plot`."""
