"""Device backends. Each is a small module with one class implementing :class:`base.Backend`;
:data:`REGISTRY` maps the ``backend.type`` of a sensors file to it."""
from railvib.acquisition.backends.base import Backend, RawBlock  # noqa: F401


def registry():
    from railvib.acquisition.backends.audio import AudioBackend
    from railvib.acquisition.backends.file import FileBackend
    from railvib.acquisition.backends.seedlink import SeedLinkBackend
    from railvib.acquisition.backends.serial_line import SerialBackend
    from railvib.acquisition.backends.sim_world import SimWorldBackend
    from railvib.acquisition.backends.udp_shake import ShakeUdpBackend
    return {"file": FileBackend, "udp": ShakeUdpBackend, "serial": SerialBackend, "sim": SimWorldBackend,
            "seedlink": SeedLinkBackend, "audio": AudioBackend}
