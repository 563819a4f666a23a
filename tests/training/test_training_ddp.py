"""DDP on CPU: two processes with the gloo backend train a few steps and end with identical weights."""

import os
import socket

import pytest
import torch
import torch.multiprocessing as mp
from safetensors.torch import load_file, save_file

from buds.data.synthetic import write_restab_set


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _worker(rank: int, world_size: int, port: int, data: str, out: str, dump: str) -> None:
    import torch.distributed as dist

    from buds.training import preset_config, run

    torch.set_num_threads(1)
    os.environ.update(
        MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank), WORLD_SIZE=str(world_size), LOCAL_RANK=str(rank)
    )
    config = preset_config(
        "restab",
        "quick",
        data=data,
        out=out,
        epochs=2,
        batch_size=4,
        image_size=(64, 48),
        augment_factor=1,
        progress=False,
        valid_fraction=0.25,
    )
    result = run(config)
    state = {k: v.detach().contiguous().clone() for k, v in result.model.state_dict().items()}
    save_file(state, os.path.join(dump, f"rank{rank}.safetensors"))
    dist.destroy_process_group()


@pytest.mark.slow
def test_two_process_gloo_ranks_end_identical(tmp_path):
    data = write_restab_set(tmp_path / "rs.hdf5", episodes=4, steps=4, size=(64, 48))
    out = tmp_path / "run"
    mp.spawn(_worker, args=(2, _free_port(), str(data), str(out), str(tmp_path)), nprocs=2, join=True)
    w0, w1 = (load_file(str(tmp_path / f"rank{r}.safetensors")) for r in (0, 1))
    assert w0.keys() == w1.keys()
    assert all(torch.equal(w0[k], w1[k]) for k in w0)
    saved = load_file(str(out / "model.safetensors"))
    assert all(torch.equal(saved[k], w0[k]) for k in w0)
    assert (out / "metrics.json").exists()
