"""Package data: the MJCF robots and the shipped policy checkpoints, found with importlib.resources."""

from importlib.resources import files
from pathlib import Path


def asset_path(name: str) -> Path:
    """Absolute path of a file shipped in locobench.assets (e.g. "quadruped.xml")."""
    path = Path(str(files(__name__).joinpath(name)))
    if not path.exists():
        raise FileNotFoundError(f"no asset named {name!r} in {path.parent}")
    return path
