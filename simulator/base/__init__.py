"""The simulator's bottom layer: what every part of it builds on, importing none of them.

- :mod:`simulator.base.errors`: the one exception base, :class:`SimulatorError`, and
  :class:`SimConfigError` (a simulation file that cannot be used).
- :mod:`simulator.base.params`: an autopilot's parameter store as ArduPilot keeps it (named,
  typed, in a fixed order), which the ArduSub model, the parameter protocol and the set-up
  tools share.

The ArduSub model (:mod:`simulator.ardusub`) and MAVLink FTP (:mod:`simulator.ftp`) import
these; the simulator's top-level modules assemble the parts.
"""
