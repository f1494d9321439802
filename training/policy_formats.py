"""Write a policy in the formats other tools deploy: locobench's own, TorchScript and ONNX.

TorchScript and ONNX files carry their contract (controllers/policy_contract.py) inside (a
TorchScript extra file, ONNX metadata) and beside them as FILE.contract.json, so a reader needs
nothing else to run them; locobench's own format records what its contract is made from in its
meta. ONNX goes through `torch.onnx.export` (the torch.export-based exporter) and is checked with
`onnx.checker`.
"""

from __future__ import annotations

import logging
import warnings
from pathlib import Path
from typing import Any

import torch
from locobench.controllers.policy_contract import (
    ONNX_METADATA_KEY,
    TORCHSCRIPT_EXTRA_FILE,
    PolicyContract,
    sidecar_path,
)
from locobench.controllers.policy_files import KINDS, contract_text_of
from locobench.controllers.ppo import PolicyNetwork, save_policy


def write_policy(network: PolicyNetwork, meta: dict[str, Any], contract: PolicyContract, out: str | Path,
                 fmt: str = "locobench") -> list[Path]:
    """Write `network` as `fmt` to `out` (TorchScript and ONNX with the contract beside); returns the
    files written."""
    if fmt not in KINDS:
        raise ValueError(f"unknown policy format {fmt!r}; expected one of: {', '.join(KINDS)}")
    out = Path(out)
    n_inputs = network.linear_layers()[0].in_features
    if n_inputs != contract.obs_size:
        raise ValueError(f"the network takes {n_inputs} inputs, its contract's observation has {contract.obs_size}")
    out.parent.mkdir(parents=True, exist_ok=True)
    network = network.eval()
    if fmt == "locobench":  # its meta is its contract: a second copy beside it could only go stale
        save_policy(out, network, meta)
        return [out]
    if fmt == "torchscript":
        with torch.no_grad(), warnings.catch_warnings():  # torch 2.13 deprecates TorchScript; others deploy it
            warnings.simplefilter("ignore", DeprecationWarning)
            module = torch.jit.trace(network, torch.zeros(1, n_inputs))
            torch.jit.save(module, str(out), _extra_files={TORCHSCRIPT_EXTRA_FILE: contract_text_of(contract)})
    else:
        write_onnx(network, n_inputs, contract, out)
    side = sidecar_path(out)
    side.write_text(contract.dumps())
    return [out, side]


def write_onnx(network: torch.nn.Module, n_inputs: int, contract: PolicyContract, out: Path) -> None:
    """ONNX with input `obs` (batch, n_inputs), output `action` (batch, n_joints) and the contract in
    its metadata; checked by onnx.checker before it is kept."""
    import onnx

    batch = torch.export.Dim("batch", min=1, max=4096)
    registry = logging.getLogger("torch.onnx._internal.exporter._registration")
    level = registry.level
    registry.setLevel(logging.ERROR)  # it warns about every torchvision operator it cannot register
    try:
        program = torch.onnx.export(network, (torch.zeros(2, n_inputs),), input_names=["obs"],
                                    output_names=["action"], dynamic_shapes=({0: batch},), dynamo=True, verbose=False)
    finally:
        registry.setLevel(level)
    model = program.model_proto
    entry = model.metadata_props.add()
    entry.key, entry.value = ONNX_METADATA_KEY, contract_text_of(contract)
    onnx.checker.check_model(model, full_check=True)
    onnx.save(model, str(out))
