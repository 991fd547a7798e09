

def loopback_if_local(address: str | None) -> None:
    """Keep a private one-machine Ray instance on 127.0.0.1 (call before ``import ray``).

    Ray binds its servers to the machine's network address even for a local instance; with
    ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` it uses the loopback address instead.  Joining a cluster
    (``address`` given) leaves Ray's default alone, since other machines must reach this one.
    """
    import os

    if not address:
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
