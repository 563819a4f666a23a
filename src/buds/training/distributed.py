"""Multi-process training through ``torchrun`` (DDP): process group set-up from the environment.

``torchrun --nproc_per_node N -m buds.cli.main train ...`` sets ``RANK``/``WORLD_SIZE``/``LOCAL_RANK``; a
plain run has none of them and trains in one process. NCCL on CUDA, gloo on CPU. Only rank 0 writes files.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class DistInfo:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def enabled(self) -> bool:
        return self.world_size > 1


def init_distributed(device: str) -> DistInfo:
    """Join the process group described by the environment (if any) and return this process's place."""
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    if world_size <= 1:
        return DistInfo()
    info = DistInfo(int(os.environ["RANK"]), world_size, int(os.environ.get("LOCAL_RANK", "0")))
    if not dist.is_initialized():
        backend = "nccl" if device.startswith("cuda") else "gloo"
        dist.init_process_group(backend=backend, rank=info.rank, world_size=world_size)
    return info


def device_for(device: str, info: DistInfo) -> torch.device:
    """The torch device of this process: ``cuda:<local_rank>`` under DDP on CUDA."""
    if device.startswith("cuda"):
        if not torch.cuda.is_available():
            from buds.errors import ConfigError

            raise ConfigError("device='cuda' but no CUDA GPU is visible; use --device cpu")
        return torch.device(f"cuda:{info.local_rank}") if info.enabled else torch.device(device)
    return torch.device("cpu")


def barrier(info: DistInfo) -> None:
    if info.enabled:
        dist.barrier()


def broadcast_buffers(module: torch.nn.Module, info: DistInfo) -> None:
    """Copy rank 0's buffers (BatchNorm statistics) to every rank, so all ranks end identical."""
    if info.enabled:
        for buf in module.buffers():
            dist.broadcast(buf, src=0)


def all_mean(value: float, info: DistInfo) -> float:
    if not info.enabled:
        return value
    t = torch.tensor([value], dtype=torch.float64)
    dist.all_reduce(t)
    return float(t.item() / info.world_size)
