"""service: the thrust-allocation daemon (`rovalloc run`) and its configuration, tuning and CLI.

Kept import-light on purpose (the daemon must start fast): submodules are imported where used,
e.g. `service.config.load_service_config`, `service.daemon.Daemon`, `service.params`.
"""

from service.errors import ConfigError, ServiceError

__all__ = ["ConfigError", "ServiceError"]
