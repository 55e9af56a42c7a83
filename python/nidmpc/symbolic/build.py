"""Compiling generated C into a cached shared object.

The object's file name carries a hash of the source and of the compile command, so that an
unchanged problem is compiled once per cache directory. Each compile writes a temporary file in
the cache directory and renames it into place, so that processes compiling the same problem at
the same time never load a half-written object.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path

#: Environment variable naming the cache directory (overrides XDG_CACHE_HOME/nidmpc).
CACHE_ENV = "NIDMPC_CACHE_DIR"
#: Environment variable naming the C compiler (default: cc from PATH).
COMPILER_ENV = "CC"
FLAGS = ("-O2", "-fPIC", "-shared")


def cache_dir(path: str | os.PathLike[str] | None = None) -> Path:
    """The cache directory: path, else $NIDMPC_CACHE_DIR, $XDG_CACHE_HOME/nidmpc or
    ~/.cache/nidmpc."""
    if path is not None:
        return Path(path)
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "nidmpc"


def include_dir() -> Path:
    """Where nidmpc/c_problem.h is: installed beside the package, or in the source tree."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here / "include", here.parent.parent / "cpp" / "include"):
        if (candidate / "nidmpc" / "c_problem.h").is_file():
            return candidate
    raise RuntimeError(
        "nidmpc/c_problem.h not found beside the nidmpc package nor in a source tree; "
        "reinstall nidmpc"
    )


def compiler(command: str | None = None) -> list[str]:
    """The compiler command: command, else $CC, else cc, found on PATH."""
    words = shlex.split(command or os.environ.get(COMPILER_ENV) or "cc")
    if not words or shutil.which(words[0]) is None:
        raise RuntimeError(
            f"C compiler {words[0] if words else command!r} not found on PATH: install a C "
            f"compiler (Debian: gcc) or pass compiler= / set ${COMPILER_ENV}"
        )
    return words


def build(
    source: str,
    name: str,
    *,
    cache: str | os.PathLike[str] | None = None,
    compiler_command: str | None = None,
) -> Path:
    """The shared object compiled from source (C), from the cache when it is there."""
    cc = compiler(compiler_command)
    include = include_dir()
    header = (include / "nidmpc" / "c_problem.h").read_bytes()
    command = [*cc, *FLAGS, f"-I{include}"]
    key = hashlib.sha256()
    for part in (source.encode(), header, "\0".join([*cc, *FLAGS]).encode()):
        key.update(part)
        key.update(b"\0")
    digest = key.hexdigest()[:24]
    directory = cache_dir(cache)
    target = directory / f"{_safe(name)}-{digest}.so"
    if target.is_file():
        return target
    directory.mkdir(parents=True, exist_ok=True)
    c_file = directory / f"{_safe(name)}-{digest}.c"
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{target.stem}-", suffix=".so")
    os.close(fd)
    fd_c, tmp_c = tempfile.mkstemp(dir=directory, prefix=f".{target.stem}-", suffix=".c")
    try:
        with os.fdopen(fd_c, "w") as out:
            out.write(source)
        run = subprocess.run(
            [*command, "-o", tmp, tmp_c, "-lm"], capture_output=True, text=True, check=False
        )
        if run.returncode != 0:
            raise RuntimeError(
                f"compiling problem '{name}' failed ({shlex.join(cc)} exit {run.returncode}):\n"
                f"{run.stderr.strip()}"
            )
        os.replace(tmp_c, c_file)  # kept beside the object for reading
        os.replace(tmp, target)
    finally:
        for leftover in (tmp, tmp_c):
            if os.path.exists(leftover):
                os.unlink(leftover)
    return target


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)[:48] or "problem"
