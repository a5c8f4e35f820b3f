"""Where a sweep's tasks run on Ray: a local Ray started for the sweep, on this machine's
loopback only, or an existing cluster joined at `--address`.

The local Ray binds and connects every one of its sockets to 127.0.0.1: its node address is
127.0.0.1 (`RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0` makes Ray keep it, as it does on a laptop,
instead of replacing it with the machine's network address; its servers then listen on
127.0.0.1 alone), the dashboard is off and so is usage reporting (`RAY_USAGE_STATS_ENABLED=0`).
It is always a new Ray (`address="local"`): a cluster already running on this machine, or one
named by `RAY_ADDRESS`, is joined only with an explicit `--address`. A cluster at a loopback
address (one started with `ray start --head --node-ip-address 127.0.0.1`) is joined as this
machine's loopback node too: otherwise Ray would take the machine's network address for the
driver and look for the cluster's raylet there.
Reaching other machines takes an explicit address: see docs/sweep.md for starting a cluster.
"""

from __future__ import annotations

import importlib.util
import ipaddress
import os
from collections.abc import Iterator
from contextlib import contextmanager

from torobo.tools.sweep.errors import SweepError

LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}
"""Set before Ray is imported (it reads them then) and inherited by its processes."""
WORKER_ENV = {"RAY_worker_niceness": "0"}
"""A local Ray's workers at the sweep's own priority. Ray starts them at nice 15 by default:
beside two CPU-bound processes at nice 0 each worker got about 3 % of a core (6 s of CPU in 8
minutes) and four sessions of 50 steps did not end in 400 s, while the same sessions one by
one in the driver took a minute."""


def ray_installed() -> bool:
    """Whether Ray is installed (the `sweep` extra); it is not imported here, as it must be
    imported after `LOOPBACK_ENV` is set."""
    return importlib.util.find_spec("ray") is not None


@contextmanager
def ray_cluster(address: str | None, workers: int | None) -> Iterator[object]:
    """Ray, initialised for the sweep and shut down afterwards: joined at `address`, or (None)
    a local Ray of `workers` CPUs (default: this machine's cores) on loopback only.

    Raises:
        SweepError: Ray is not installed, the node of a local or loopback Ray is not on
            loopback (Ray was imported before these settings could apply), or the cluster
            cannot be reached.
    """
    if not ray_installed():
        raise SweepError("Ray is not installed: pip install -e '.[sweep]', or run with --serial")
    local = address is None or _on_loopback(address)
    if local:
        os.environ.update(LOOPBACK_ENV)
    if address is None:
        os.environ.update(WORKER_ENV)
    import ray

    if ray.is_initialized():
        raise SweepError("Ray is already initialised in this process; run the sweep in a new one")
    try:
        if address is None:
            ray.init(
                address="local",  # a new Ray, never one found on this machine (RAY_ADDRESS)
                num_cpus=workers or os.cpu_count(),
                _node_ip_address="127.0.0.1",
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
            )
        else:
            ray.init(
                address=address,
                log_to_driver=False,
                configure_logging=False,
                _node_ip_address="127.0.0.1" if local else None,  # None: Ray's default
            )
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise SweepError(f"Ray at {address or 'this machine'}: {exc}") from None
    try:
        node = ray.util.get_node_ip_address()
        if local and not ipaddress.ip_address(node).is_loopback:
            raise SweepError(
                f"the loopback Ray's node address is {node}, not loopback: Ray was imported "
                "before the sweep could keep it on this machine; run the sweep in a new process"
            )
        yield ray
    finally:
        ray.shutdown()


def _on_loopback(address: str) -> bool:
    """Whether a cluster address (`HOST:PORT`, `ray://HOST:PORT`) names this machine's loopback."""
    host = address.split("://", 1)[-1].rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
