"""Policy files of every kind locobench runs: its own format, TorchScript and ONNX.

`open_policy` tells the kind from the file's content (not its suffix), loads it without running
pickled code, and returns a `PolicyRunner` (observation row in, action out) with the contract the
file carries, if any. A file of another kind is a one-line error that says what it is and what to
do with it.

ONNX files hold a graph of operators and weights, no code; they run in onnxruntime (the `onnx`
extra, which `make` installs). A TorchScript file is a program that runs when it loads (PyTorch's
security policy: running an untrusted model is running untrusted code), so it is loaded only when
the caller says its source is trusted (`ppo:trust_code=true`).
"""

from __future__ import annotations

import json
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from locobench.controllers.policy_contract import (
    ONNX_METADATA_KEY,
    TORCHSCRIPT_EXTRA_FILE,
    PolicyContract,
    contract_from_text,
)
from locobench.controllers.torch_files import is_sb3_zip

KINDS = ("locobench", "torchscript", "onnx")


class PolicyRunner(Protocol):
    n_inputs: int | None  # None where the file does not say (a TorchScript module)
    n_outputs: int | None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """(n_inputs,) float32 observation -> (n_outputs,) float64 action."""


def file_kind(path: Path) -> str:
    """What a file holds: torchscript | onnx | sb3 | torch (locobench's own or another torch.save) |
    contract | text | unknown. From the content: torch's files are zips, ONNX files are protobuf
    (binary: field tags and lengths are control bytes), text is printable."""
    if zipfile.is_zipfile(path):
        if is_sb3_zip(path):
            return "sb3"
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
        if any(n.endswith("/constants.pkl") for n in names) and any("/code/" in n for n in names):
            return "torchscript"
        return "torch"  # locobench-policy-v1 or another torch.save; the loader tells which
    with path.open("rb") as f:
        head = f.read(4096)
    text = _printable(head)
    if text is not None and text.strip():
        return "contract" if text.lstrip().startswith("{") and "locobench-policy-contract" in text else "text"
    return "onnx" if _is_onnx(path) else "unknown"


def _printable(head: bytes) -> str | None:
    """The bytes as text if they are printable UTF-8 (a multi-byte character cut at the end allowed)."""
    for cut in range(4):
        try:
            text = head[:len(head) - cut].decode("utf-8").removeprefix("\ufeff")  # a byte-order mark is text's
        except UnicodeDecodeError:
            continue
        return text if text.replace("\n", "").replace("\r", "").replace("\t", "").isprintable() else None
    return None


def _is_onnx(path: Path) -> bool:
    try:
        import onnx
    except ImportError:
        return path.suffix == ".onnx"
    try:
        model = onnx.load(str(path), load_external_data=False)
    except Exception:  # noqa: BLE001 - not protobuf, or not a ModelProto
        return False
    if any(t.data_location == onnx.TensorProto.EXTERNAL for t in _tensors(model.graph)):
        raise ValueError(f"{path} is an ONNX model whose weights are in other files (external data): save it "
                         f"as one file (onnx.save_model(model, path, save_as_external_data=False))")
    return len(model.graph.node) > 0


def _tensors(graph: Any) -> list[Any]:
    """Every tensor a graph holds: its initializers and its nodes' tensor attributes, subgraphs included."""
    out = list(graph.initializer)
    for node in graph.node:
        for attr in node.attribute:
            out += ([attr.t] if attr.HasField("t") else []) + list(attr.tensors)
            for sub in ([attr.g] if attr.HasField("g") else []) + list(attr.graphs):
                out += _tensors(sub)
    return out


@dataclass
class TorchRunner:
    """A torch module (locobench's PolicyNetwork or a TorchScript module) on one thread."""

    module: Any
    n_inputs: int | None
    n_outputs: int | None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.module(torch.as_tensor(obs, dtype=torch.float32)[None])[0].numpy().astype(np.float64)


class OnnxRunner:
    """An ONNX model with one input (batch, n) and one output (batch, m), in onnxruntime."""

    def __init__(self, path: Path):
        try:
            import onnxruntime as ort
        except ImportError as exc:
            raise ValueError(f"{path} is an ONNX model, and running one needs onnxruntime: "
                             f"pip install 'locobench[onnx]' (make installs it)") from exc
        options = ort.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = 1  # small matrices: one core is faster
        try:
            self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own exception types
            raise ValueError(f"{path} is not an ONNX model onnxruntime can run: {str(exc).splitlines()[0]}") from exc
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        if len(inputs) != 1:
            raise ValueError(f"{path}: the ONNX model has {len(inputs)} inputs; a policy has one (the observation)")
        self.input_name = inputs[0].name
        self.n_inputs = _last_dim(inputs[0].shape)
        self.n_outputs = _last_dim(outputs[0].shape)
        meta = self.session.get_modelmeta().custom_metadata_map
        self.contract_text: str | None = meta.get(ONNX_METADATA_KEY)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        out = self.session.run(None, {self.input_name: np.asarray(obs, dtype=np.float32)[None]})[0]
        return np.asarray(out, dtype=np.float64).reshape(-1)


def _last_dim(shape: Any) -> int | None:
    return shape[-1] if shape and isinstance(shape[-1], int) else None


def open_policy(path: str | Path, trust_code: bool = False
                ) -> tuple[PolicyRunner, PolicyContract | None, dict[str, Any] | None]:
    """(runner, the contract the file carries or None, the native file's meta or None)."""
    from locobench.controllers.ppo import POLICY_FORMAT, load_policy

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no policy file at {path}" + (" (a directory)" if path.is_dir() else ""))
    kind = file_kind(path)
    if kind in ("torch", "sb3", "unknown"):  # unknown: torch's legacy (non-zip) format, or torch.load's reason
        network, meta = load_policy(path)  # says what a state_dict, a training checkpoint or an SB3 zip is
        layers = network.linear_layers()
        return TorchRunner(network, layers[0].in_features, layers[-1].out_features), None, meta
    if kind == "torchscript" and not trust_code:
        raise ValueError(f"{path} is TorchScript, a program that runs when it loads: pass ppo:trust_code=true "
                         f"(policy check --trust-code) if you trust its source, or export it to ONNX")
    if kind == "torchscript":
        extra = {TORCHSCRIPT_EXTRA_FILE: ""}
        try:
            with warnings.catch_warnings():  # torch 2.13 deprecates TorchScript; legged_gym and rsl-rl deploy it
                warnings.simplefilter("ignore", DeprecationWarning)
                module = torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
        except Exception as exc:  # noqa: BLE001 - RuntimeError from the TorchScript loader
            raise ValueError(f"{path} looks like TorchScript but does not load: {str(exc).splitlines()[0]}") from exc
        module.eval()
        text = extra[TORCHSCRIPT_EXTRA_FILE]
        text = text.decode() if isinstance(text, bytes) else text
        contract = contract_from_text(text, f"{path} (its embedded contract)") if text else None
        return TorchRunner(module, None, None), contract, None
    if kind == "onnx":
        runner = OnnxRunner(path)
        text = runner.contract_text
        contract = contract_from_text(text, f"{path} (its ONNX metadata)") if text else None
        return runner, contract, None
    if kind == "contract":
        raise ValueError(f"{path} is a policy contract, not a policy: pass it as contract={path} beside "
                         f"policy=FILE (or name the policy file, and keep this beside it as FILE.contract.json)")
    raise ValueError(f"{path} is a text file, not a {POLICY_FORMAT} policy, a TorchScript file (torch.jit.save) "
                     f"or an ONNX model: point ppo:policy= at the policy itself")


def contract_text_of(contract: PolicyContract) -> str:
    """The contract as the compact JSON embedded in ONNX and TorchScript files."""
    return json.dumps(contract.to_json(), separators=(",", ":"))
