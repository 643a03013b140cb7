"""service.autopilot: the autopilot side of the product.

Our ArduSub Lua script (`rovalloc.lua`; `service.autopilot.script` holds its name, version,
parameters and text; the contract is docs/autopilot-script.md), the rules its parameters and
ArduSub's must satisfy (`requirements`), the daemon's checks of the autopilot (`preflight`) and
the pilot's frames re-encoded for it (`manual`). The daemon's dealings with the autopilot, which
act on its thrust control, are `service.daemon.autopilot_link`.
"""
