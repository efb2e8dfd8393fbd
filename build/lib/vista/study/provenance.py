"""Which code made a result: package version, git commit and dirty flag, and a source hash.

    from vista.study.provenance import code_version
    code_version()  # {"version": "0.1.0", "commit": "ce9347d...", "dirty": False, "source": "3f2a..."}

`source` is the SHA-256 of the project's code (every .py and .yaml file under vista/,
vista_kernels/, experiments/ and the configs, by relative path and content). Resume compares it:
it changes with every change to the code or the configs, committed or not, and not with commits
that touch only docs/ or results, so committing a sweep's results does not make its finished
trials stale. `commit` and `dirty` (uncommitted changes to those same paths) are recorded for
the report; both are None outside a git checkout (an installed wheel), where `version` and
`source` still identify the code.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import pathlib
import subprocess

from vista.study.configs import config_dir

# The folders whose files make the numbers (configs come from config_dir(): the checkout's
# configs/ or the installed package's copy).
CODE_PACKAGES = ("vista", "vista_kernels", "experiments")
_SUFFIXES = (".py", ".yaml")


def _package_dirs() -> dict[str, pathlib.Path]:
    import importlib

    dirs = {}
    for name in CODE_PACKAGES:
        module = importlib.import_module(name)
        dirs[name] = pathlib.Path(module.__file__).resolve().parent
    dirs["configs"] = config_dir()
    return dirs


def source_hash(dirs: dict[str, pathlib.Path] | None = None) -> str:
    """SHA-256 over (relative path, content) of every .py / .yaml file of the code folders."""
    digest = hashlib.sha256()
    for name, root in sorted((dirs or _package_dirs()).items()):
        files = sorted(p for p in root.rglob("*") if p.suffix in _SUFFIXES and p.is_file() and "__pycache__" not in p.parts)
        for path in files:
            digest.update(f"{name}/{path.relative_to(root).as_posix()}\0".encode())
            digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def _git(root: pathlib.Path, *args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_state(dirs: dict[str, pathlib.Path] | None = None) -> tuple[str | None, bool | None]:
    """(commit, dirty) of the checkout holding the code, or (None, None) outside git."""
    dirs = dirs or _package_dirs()
    root = dirs["vista"].parent
    top = _git(root, "rev-parse", "--show-toplevel")
    if top is None or pathlib.Path(top).resolve() != root:
        return None, None  # an installed copy (site-packages is no checkout of ours)
    commit = _git(root, "rev-parse", "HEAD")
    paths = [str(p.relative_to(root)) for p in dirs.values() if p.is_relative_to(root)]
    status = _git(root, "status", "--porcelain", "--untracked-files=no", "--", *paths)
    return commit, (None if status is None else bool(status))


def _version() -> str | None:
    try:
        return importlib.metadata.version("vista")
    except importlib.metadata.PackageNotFoundError:
        import vista

        return getattr(vista, "__version__", None)


@functools.cache
def code_version() -> dict:
    """{"version", "commit", "dirty", "source"} of the running code (computed once per process)."""
    dirs = _package_dirs()
    commit, dirty = git_state(dirs)
    return {"version": _version(), "commit": commit, "dirty": dirty, "source": source_hash(dirs)}


def short(code: dict | None) -> str:
    """A code version for tables: "ce9347d", "ce9347d+dirty", "v0.1.0 3f2a91c" (no git) or "legacy"."""
    if not code:
        return "legacy"
    if code.get("commit"):
        return code["commit"][:7] + ("+dirty" if code.get("dirty") else "")
    return f"v{code.get('version')} src {str(code.get('source', ''))[:7]}"
