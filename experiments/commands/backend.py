"""The ``--backend local|ray [--address ADDR]`` options of the sweeps and of ``apprentice race``.

``local`` (the default) runs the tasks in this process or a local process pool of
``--jobs`` processes; ``ray`` runs them on the Ray cluster at ``--address`` (``ray start
--head`` prints it; ``auto`` finds the cluster this machine belongs to) or, without an
address, on a local Ray instance of ``--jobs`` CPUs (default: all). Both give the same
numbers: every task carries its own seeds (see docs/cluster.md).
"""

from __future__ import annotations

import argparse

from sim.executor import BACKENDS, Executor


def add_backend_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=BACKENDS, default="local",
                   help="where the independent runs go: local (this machine's processes, the default) or ray")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="with --backend ray: the cluster to join (e.g. 'auto' or HEAD_IP:6379); "
                        "default: start a local Ray instance")


def executor_from(args: argparse.Namespace, jobs: int | None) -> Executor:
    """The Executor the options name; ``jobs`` local processes (or the local Ray instance's CPUs)."""
    backend, address = getattr(args, "backend", "local"), getattr(args, "address", None)
    if address is not None and backend != "ray":
        raise ValueError("--address names a Ray cluster: it needs --backend ray")
    if jobs is not None and jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {jobs}")
    if backend == "ray":
        return Executor("ray", address=address, cpus=jobs if address is None else None)
    return Executor("local", jobs or 1)


def backend_flags(args: argparse.Namespace) -> str:
    """The options as they go into a results file's command line (empty for the default)."""
    if getattr(args, "backend", "local") == "local":
        return ""
    return " --backend ray" + (f" --address {args.address}" if getattr(args, "address", None) else "")
