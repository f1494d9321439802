"""What code made a record: the commit, whether that code was committed, the package version, and
hashes of the source an episode runs, of the compiled robot model and of the policy file.

The source hash covers every `locobench` module an episode of that controller can load: the
closure, over `import` statements (those inside functions too, not those under `if
TYPE_CHECKING:`), of the episode runner and the controller's own factory module, with each
package's `__init__`, less `locobench.training` (a robot module's training() imports it, and no
episode calls that). The controller registry imports
a controller's module only when one is built, so `ppo`'s closure holds no stepping stack and
editing `stepping.py` changes the hash (and reruns the episodes) of `convex_mpc`, not of `ppo`.
A controller given by import path adds its own module's file, and a robot given by one (or by an
entry point) the closure of its factory's module. A test checks that every module an
episode really loads is in its closure.

The source hash is of each module's syntax tree without docstrings: rewording a comment or a
docstring reruns nothing, any change to the code does. These hashes are in every record's resume
key, so a results directory never answers a job with an episode run by other code. The commit and
`dirty` are recorded beside them to say where the code can be found; they are not in the key (a
commit that changes only the report reruns nothing).
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import inspect
import subprocess
from functools import cache
from pathlib import Path
from typing import Any

from locobench.eval.code_identity import CodeIdentity, package_version

PACKAGE = "locobench"
EPISODE_ROOTS = ("locobench.eval.runner",)  # what every episode runs besides its controller
PLUGIN_ROOTS = ("locobench.eval.plugin_host",)  # ... and a plug-in's, run in a process of its own
# code no episode runs: the recipes a robot module's training() builds (only `locobench train` calls
# it), so that editing a training recipe reruns no evaluation
NOT_IN_EPISODES = ("locobench.training",)
DIGITS = 16  # hex digits of sha256 kept: enough to tell versions apart, short enough to read


def _module_file(name: str) -> Path | None:
    try:
        found = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    if found is None or not found.origin or not found.origin.endswith(".py"):
        return None
    return Path(found.origin)


def _is_type_checking(node: ast.AST) -> bool:
    """`if TYPE_CHECKING:` (or `typing.TYPE_CHECKING`): a block that never runs."""
    if not isinstance(node, ast.If):
        return False
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _run_nodes(tree: ast.AST) -> list[ast.AST]:
    """Every node of the tree except the bodies of `if TYPE_CHECKING:` blocks."""
    out, todo = [], [tree]
    while todo:
        node = todo.pop()
        out.append(node)
        children = node.orelse if _is_type_checking(node) else list(ast.iter_child_nodes(node))
        todo.extend(children)
    return out


def _imports(path: Path, name: str, is_package: bool, packages: tuple[str, ...] = (PACKAGE,)) -> set[str]:
    """The modules of `packages` (locobench's) a module's import statements name (anywhere in it but
    `if TYPE_CHECKING:` blocks), and the `from X import y` names that are themselves modules; none
    of NOT_IN_EPISODES."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out: set[str] = set()
    package = name if is_package else name.rpartition(".")[0]
    for node in _run_nodes(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolved against this module's package
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return {m for m in out if _within(m, packages) and not _within(m, NOT_IN_EPISODES)}


def _within(module: str, packages: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


@cache
def module_closure(roots: tuple[str, ...], packages: tuple[str, ...] = (PACKAGE,)) -> tuple[tuple[str, Path], ...]:
    """(module name, file) of every module of `packages` (locobench's) reachable from `roots` by
    imports, with the `__init__` of every package on the way, sorted by name."""
    found: dict[str, Path] = {}
    todo = list(roots)
    while todo:
        name = todo.pop()
        if name in found:
            continue
        parents = name.split(".")
        todo += [".".join(parents[:k]) for k in range(2, len(parents))]  # the packages' __init__s run first
        path = _module_file(name)
        if path is None:  # a name imported from a module (not a module), or the namespace package itself
            continue
        found[name] = path
        todo += sorted(_imports(path, name, path.name == "__init__.py", packages) - set(found))
    return tuple(sorted(found.items()))


def episode_modules(controller_module: str, plugin: bool = False) -> tuple[tuple[str, Path], ...]:
    """The locobench modules an episode of a controller defined in `controller_module` can load: a
    built-in's, or a plug-in's (run in the plug-in host, with the locobench code it imports)."""
    roots = EPISODE_ROOTS + (PLUGIN_ROOTS if plugin else ()) + (controller_module,)
    return module_closure(tuple(roots))


def _code_of(path: Path) -> bytes:
    """What a Python file does, not how it reads: its syntax tree without docstrings (comments are not
    in it), so that a reworded comment or docstring reruns nothing while any change to the code does."""
    try:
        tree = ast.parse(path.read_text(), filename=str(path))
    except (SyntaxError, UnicodeDecodeError):
        return path.read_bytes()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree, annotate_fields=False, include_attributes=False).encode()


def _digest(paths: list[Path], root: Path | None) -> str:
    h = hashlib.sha256()
    for path in paths:
        label = str(path.relative_to(root)) if root and path.is_relative_to(root) else path.name
        content = _code_of(path) if path.suffix == ".py" else path.read_bytes()
        h.update(label.encode() + b"\0" + content + b"\0")
    return h.hexdigest()[:DIGITS]


def file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:DIGITS]


def plugin_files(path: str) -> list[Path]:
    """The source files of a `module:Factory` plug-in: its module and, if elsewhere, the factory's own
    (a factory with no source file of its own, a functools.partial say, adds none). Data files it
    loads are not seen: name their version in its options."""
    module_name, _, attr = path.partition(":")
    module = importlib.import_module(module_name)
    sources = {inspect.getsourcefile(module)}
    target: Any = module
    for name in attr.split("."):  # an entry point may name a class's attribute: Robots.spec
        target = getattr(target, name, None)
    try:
        sources.add(inspect.getsourcefile(target))
    except TypeError:
        pass
    return sorted(Path(p) for p in sources if p)


def _sibling_modules(file: Path) -> list[Path]:
    """The modules beside a robot file that it imports by name (a helper holding its gains, say):
    the robot's code as much as the file itself."""
    tree = ast.parse(file.read_text(), filename=str(file))
    names = set()
    for node in _run_nodes(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module.split(".")[0])
    found = []
    for name in sorted(names):
        for candidate in (file.parent / f"{name}.py", file.parent / name / "__init__.py"):
            if candidate.is_file() and candidate != file:
                found.append(candidate)
    return found


def robot_source_files(factory: str) -> list[Path]:
    """The files a robot factory (`module:factory` or `file.py:factory`) runs: its module, the
    modules of its own top-level package it imports (a file's: the modules beside it that it
    imports), and the locobench modules."""
    from locobench.envs.robots import robot_file

    file = robot_file(factory)
    if file is None:  # its own package's modules too: a spec's gains may live in a helper module
        module = factory.partition(":")[0]
        return [p for _, p in module_closure((module,), (PACKAGE, module.split(".")[0]))] + plugin_files(factory)
    imported = tuple(sorted(_imports(file, file.stem, False)))
    return [file] + _sibling_modules(file) + [p for _, p in module_closure(imported)]


def mjb_hash(model: Any) -> str:
    """Hash of a compiled MuJoCo model (its MJB bytes)."""
    import mujoco
    import numpy as np

    buffer = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    return hashlib.sha256(buffer.tobytes()).hexdigest()[:DIGITS]


@cache
def model_hash(robot: str) -> str:
    """Hash of the robot's compiled model: an edited MJCF, or a MuJoCo that compiles it differently,
    is another robot."""
    from locobench.envs.robots import load_robot

    return mjb_hash(load_robot(robot).model)


def package_root() -> Path:
    """The directory holding the package's folders (envs/, controllers/, ...): the checkout."""
    return Path(__file__).resolve().parent.parent


def _git(*args: str) -> str | None:
    try:
        return subprocess.run(["git", "-C", str(package_root()), *args], capture_output=True, text=True,
                              timeout=20, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None


def git_commit() -> str:
    out = _git("rev-parse", "HEAD")
    return out.strip() if out else "unknown"


def uncommitted(paths: list[Path]) -> bool:
    """Whether any of the files differs from HEAD or is not tracked (True where git cannot tell)."""
    inside = [str(p) for p in paths if p.is_relative_to(package_root())]
    if not inside:
        return False
    out = _git("status", "--porcelain", "--untracked-files=all", "--", *inside)
    return True if out is None else bool(out.strip())


def _sources(robot: str, controller: str) -> tuple[list[Path], list[Path], str]:
    """(source files an episode runs, other files it reads (MJCF, policy), the policy's hash)."""
    from locobench.controllers.ppo import shipped_policy
    from locobench.controllers.registry import (
        CONTROLLERS,
        factory_module,
        import_factory,
        is_import_path,
        split_controller,
    )
    from locobench.envs.robots import load_robot, robot_factory_path

    name, options = split_controller(controller)
    data = [Path(load_robot(robot).mjcf)]
    policy = ""
    robot_paths: list[Path] = []
    if factory := robot_factory_path(robot):  # a robot from another package: its spec is code too
        robot_paths = robot_source_files(factory)
    if is_import_path(name):
        import_factory(name)  # a one-line error naming the path if it does not import
        module = name.partition(":")[0]
        paths = [p for _, p in episode_modules(module, plugin=True)] + plugin_files(name)
    elif name in CONTROLLERS:
        paths = [p for _, p in episode_modules(factory_module(name))]
        if name == "ppo":
            path = Path(str(options["policy"])) if "policy" in options else shipped_policy(load_robot(robot))
            contract = _contract_file(path, options.get("contract"))
            policy = "+".join(file_hash(p) for p in (path, contract) if p is not None and p.is_file())
            data += [p for p in (path, contract) if p is not None]
    else:
        raise ValueError(f"unknown controller {name!r}; available: {', '.join(CONTROLLERS)}, or package.module:Factory")
    return sorted(set(paths + robot_paths)), data, policy


def _contract_file(policy: Path, given: object) -> Path | None:
    """The contract file a ppo episode reads besides its policy: the one given (a path or a shipped
    convention's name), else the one beside the policy, if any."""
    from locobench.controllers.policy_contract import shipped_contracts, sidecar_path

    if given is not None:
        return shipped_contracts().get(str(given), Path(str(given)))
    return sidecar_path(policy) if sidecar_path(policy).is_file() else None


def source_hash(robot: str, controller: str) -> str:
    """The `source` hash of an episode, from the files as they are now."""
    return _digest(_sources(robot, controller)[0], package_root())


def code_identity(robot: str, controller: str) -> CodeIdentity:
    """The identity of the code an episode of `controller` on `robot` runs (see the module docstring).
    Raises ValueError for a controller that cannot be named (an unknown name, a plug-in that does not
    import), as make_controller would."""
    paths, data, policy = _sources(robot, controller)
    return CodeIdentity(commit=git_commit(), dirty=uncommitted(paths + data), version=package_version(),
                        source=_digest(paths, package_root()), model=model_hash(robot), policy=policy)
