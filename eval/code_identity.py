"""The identity of the code behind a record (what eval/provenance.py computes, in the main process,
once per row). Kept apart from that computation so that the episode runner, which carries an
identity into each record, does not load (and hash) the modules provenance imports to compute one."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from importlib.metadata import PackageNotFoundError, version
from typing import Any

PACKAGE = "locobench"


@dataclass(frozen=True)
class CodeIdentity:
    """The code behind a record. `source`, `model` and `policy` are in the resume key."""

    commit: str = "unknown"  # git HEAD of the checkout the package runs from
    dirty: bool = False  # a hashed source file differs from that commit (or is not in it)
    version: str = "unknown"  # the installed package's version
    source: str = ""  # the episode's locobench modules (and a plug-in's own files)
    model: str = ""  # the compiled robot model (MuJoCo's binary model file)
    policy: str = ""  # the policy file a `ppo` controller loads ('' for every other controller)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Any) -> CodeIdentity | None:
        """The identity a record carries, or None where it carries none (or not in this shape)."""
        if not isinstance(data, dict):
            return None
        try:
            return cls(**{k: data[k] for k in cls.__dataclass_fields__})
        except (KeyError, TypeError):
            return None

    @property
    def complete(self) -> bool:
        return bool(self.source and self.model and self.commit != "unknown")


def package_version() -> str:
    try:
        return version(PACKAGE)
    except PackageNotFoundError:
        return "unknown"
