"""The ways of sharing one frame, each a runner behind one contract (runner.py: `plan`, then `run` hands the
bands to a sink in row order on the root):

- runner.OneDevice: one device, its bands in row order;
- distribute.Devices: several devices of this process, one thread each, taking image blocks from one queue;
- mpi.MpiImage: MPI ranks that each hold the mesh, rank 0 handing out the image blocks (`mpiexec`);
- mpi_data.MpiData: MPI ranks that each hold a part of the mesh, fragments sent to each block's owner.

`runner_for` chooses one from the devices and the MPI communicator; mpi4py is imported only by the MPI
runners, which only a launcher's environment chooses (mpi.launched)."""

from __future__ import annotations

from .distribute import local_runner
from .runner import FrameArgs, FrameCancelled, InOrder, OneDevice, Runner

__all__ = ["FrameArgs", "FrameCancelled", "InOrder", "OneDevice", "Runner", "local_runner", "runner_for"]

DISTRIBUTE = ("image", "data")   # --distribute: how MPI ranks share a frame


def runner_for(pipelines, comm=None, distribute: str = "image", timeout: float | None = None) -> Runner:
    """The runner of PIPELINES (this process's devices) under COMM (an MPI communicator of several ranks, or
    None: this process alone), sharing frames over the ranks by DISTRIBUTE."""
    if comm is None or comm.size == 1:
        return local_runner(pipelines)
    if distribute == "data":
        from .mpi_data import TIMEOUT, MpiData

        return MpiData(pipelines, comm, TIMEOUT if timeout is None else timeout)
    from .mpi import TIMEOUT, MpiImage

    return MpiImage(pipelines, comm, TIMEOUT if timeout is None else timeout)
