"""A Dask client from what a user passed: the one place milpgrasp opens one (sweeps, cluster solves).

``dask.distributed`` is imported only here and only when asked for, so the package does not need
it (the optional extra ``milpgrasp[dask]``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import distributed


def dask_client(scheduler: str | distributed.Client, *, name: str = "scheduler",
                purpose: str = "running a sweep on a Dask cluster") -> tuple[distributed.Client, bool]:
    """``(client, own)``: `scheduler` itself when it is a client (``own`` False), else a client
    connected to the address it names (``own`` True: the caller closes it).

    `name` is the parameter the errors name, `purpose` what the ImportError says needs Dask.
    """
    try:
        import distributed
    except ImportError:
        raise ImportError(f"{purpose} needs dask.distributed: pip install milpgrasp[dask]") from None
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    if not isinstance(scheduler, str):
        raise TypeError(f"`{name}` must be an address string or a distributed.Client, got {type(scheduler).__name__}")
    try:
        return distributed.Client(scheduler, timeout="10s", set_as_default=False), True
    except OSError as exc:
        raise OSError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None
