"""Running the cases: in this process, in `workers` local processes, or as Ray tasks.

All three give the same records (`hsi.evaluate.run.case_records` depends on the case alone);
the driver appends each finished case's lines to `cases.jsonl` as it arrives, so a kill at any
point loses at most the cases in flight. Ray (`executor=ray`): `ray_address` names a running
cluster ("auto", or "host:port"; None starts a local one with `workers` CPUs); the tasks run
`case_records` with the same settings and write the motion files to the same `out` (a shared
file system, as on a cluster with one). An address that does not answer is an error before any
case runs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any

from hsi.evaluate.cases import Case

Job = tuple[Any, Case, int]   # (EvaluateConfig, case, run)


def _one(job: Job) -> list[dict[str, Any]]:
    import torch

    from hsi.evaluate.run import case_records

    torch.set_num_threads(1)  # one core per worker: workers share the machine
    cfg, case, run = job
    return case_records(cfg, case, run)


def run_local(jobs: list[Job], workers: int) -> Iterator[list[dict[str, Any]]]:
    """Each job's records, in this process (workers=1) or `workers` forked processes."""
    if workers <= 1 or len(jobs) <= 1:
        from hsi.evaluate.run import case_records

        for cfg, case, run in jobs:
            yield case_records(cfg, case, run)
        return
    import multiprocessing as mp

    with mp.get_context("fork").Pool(min(workers, len(jobs))) as pool:
        yield from pool.imap_unordered(_one, jobs)


def connect_ray(address: str | None, workers: int) -> Any:
    """`ray` initialised (a clear error for an address that does not answer)."""
    try:
        import ray
    except ImportError:
        raise ValueError("executor=ray needs the ray package (pip install 'ray==2.61.0'; "
                         "tools/setup.sh installs it)") from None
    if ray.is_initialized():
        return ray
    if address and address != "auto" and not address.startswith("ray://"):
        _answers(address)   # ray.init would retry a silent address for minutes
    try:
        if address:
            ray.init(address=address, log_to_driver=False, include_dashboard=False)
        else:
            ray.init(num_cpus=workers, log_to_driver=False, include_dashboard=False)
    except (ConnectionError, RuntimeError, ValueError) as err:
        raise ValueError(f"ray_address={address!r}: no Ray cluster answers there ({err}); "
                         "start one (ray start --head) or leave ray_address out for a local "
                         "one") from None
    return ray


def _answers(address: str, timeout_s: float = 5.0) -> None:
    """A clear error unless something accepts a TCP connection at `address` ("host:port")."""
    import socket

    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout_s):
            pass
    except (OSError, ValueError) as err:
        raise ValueError(f"ray_address={address!r}: no Ray cluster answers there ({err}); "
                         "start one (ray start --head) or leave ray_address out for a local "
                         "one") from None


def run_ray(jobs: list[Job], address: str | None, workers: int
            ) -> Iterator[list[dict[str, Any]]]:
    """Each job's records from a Ray task, as they finish."""
    ray = connect_ray(address, workers)
    remote = ray.remote(num_cpus=1)(_one)
    pending = [remote.remote(job) for job in jobs]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            yield ray.get(ref)


def execute(jobs: list[Job], executor: str, workers: int, address: str | None,
            sink: Callable[[list[dict[str, Any]]], None], progress: Iterable | None = None
            ) -> None:
    """Run `jobs` with the executor and hand each case's records to `sink`."""
    source = run_ray(jobs, address, workers) if executor == "ray" else run_local(jobs, workers)
    for records in source:
        sink(records)
