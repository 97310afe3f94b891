"""The sweep's result cache: one small JSON file per finished cell, so a re-run only runs what is missing.

A cell's **key** is the SHA-256 of its identity written as canonical JSON (sorted keys, no spaces): the
experiment name, the parameters, the seed, the cell function (``module:qualname``) and the **code
version**. The code version (:func:`code_version`) is ``amosctl.__version__`` plus a hash of every source
file of the package and of the shipped data the runs read (profiles, calibrations, worlds, missions,
models), plus the cell function's own file when it lives outside the package; it is computed once per
process. Editing any of them makes every key new, so a stale result is never served.

Layout (docs/sweeps.md#the-cache)::

    <root>/<code version, 16 hex>/<experiment>/<key, 64 hex>.json

An entry is ``{"format": "amosctl-sweep-cell/1", "key", "identity", "result", "elapsed_s"}``. Reading one
that is unreadable, too large, not JSON, of another format or of another identity returns None: the cell
runs again and its entry is replaced; a damaged cache never stops a sweep.

The cache is bounded: an entry holds at most :data:`MAX_ENTRY_BYTES`, and opening a cache keeps only the
:data:`KEEP_VERSIONS` most recently used code-version folders (older ones are removed, and only the files
this module writes in them).

Writing goes through the temporary-file half of :mod:`amosctl.outputs`: :func:`~amosctl.outputs.
exclusive_temp` next to the entry, then :func:`~amosctl.outputs.replace_atomically`, so a reader never
sees half an entry and nothing planted in the folder is written through. Two steps of the output guard
are left out on purpose: :func:`~amosctl.outputs.check_output` (it refuses to replace a file it does not
recognise, and a corrupt entry is exactly what must be replaced; the folder is the cache's own) and the
``fsync`` (a cache may lose its last entries to a power cut: a lost or empty entry reads as missing and
the cell runs again, and an fsync per cell would cost more than small cells take).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from amosctl.outputs import exclusive_temp, inode_of, read_head, replace_atomically

FORMAT = "amosctl-sweep-cell/1"
"""The ``format`` of every entry; a change of layout changes it and old entries read as missing."""
MAX_ENTRY_BYTES = 256 * 1024
"""The largest entry written or read (bytes); a cell's result is a few numbers (a few hundred bytes)."""
KEEP_VERSIONS = 4
"""Code-version folders kept when a cache opens (the current one and the three used most recently)."""
_VERSION_DIR = re.compile(r"^[0-9a-f]{16}$")
_ENTRY = re.compile(r"^[0-9a-f]{64}\.json$")
_TEMP = re.compile(r"^[0-9a-f]{64}\.json\.[0-9a-f]{8}\.tmp$")
_PACKAGE = Path(__file__).resolve().parents[1]
_SOURCE_SUFFIXES = (".py",)


def canonical_json(data: Any) -> str:
    """``data`` as the one JSON text the key hashes: sorted keys, no spaces, no NaN."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _hash_tree(digest: Any, root: Path, suffixes: tuple[str, ...] | None) -> None:
    """Feed every file under ``root`` (relative path and bytes, in sorted order) into ``digest``."""
    if not root.is_dir():
        return
    for path in sorted(root.rglob("*")):
        if "__pycache__" in path.parts or not path.is_file():
            continue
        if suffixes is not None and path.suffix not in suffixes:
            continue
        digest.update(path.relative_to(root).as_posix().encode("utf-8") + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())


@functools.cache
def package_fingerprint() -> str:
    """``<version>+<sha256 of the package's sources and shipped data>``, computed once per process
    (about 10 ms: some 120 source files and under 1 MB of data)."""
    from amosctl import __version__
    from amosctl.paths import KINDS, shipped_dir

    digest = hashlib.sha256()
    _hash_tree(digest, _PACKAGE, _SOURCE_SUFFIXES)
    for kind in KINDS:
        digest.update(f"\0{kind}\0".encode())
        _hash_tree(digest, shipped_dir(kind), None)
    return f"{__version__}+{digest.hexdigest()}"


@functools.cache
def _file_hash(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def code_version(fn_module: str | None = None) -> str:
    """16 hex digits naming the code a result came from: the package (:func:`package_fingerprint`) and,
    when the cell function's module ``fn_module`` is a file outside the package (a benchmark's or a
    test's), that file too, so editing it also makes its results new."""
    parts = [package_fingerprint()]
    module = sys.modules.get(fn_module) if fn_module else None
    file = getattr(module, "__file__", None)
    if file and not Path(file).resolve().is_relative_to(_PACKAGE):
        parts.append(_file_hash(str(Path(file).resolve())))
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:16]


def cell_key(identity: Mapping[str, Any]) -> str:
    """The 64-hex key of a cell's identity (experiment, params, seed, fn, code)."""
    return hashlib.sha256(canonical_json(dict(identity)).encode("utf-8")).hexdigest()


def _read_small(path: Path, limit: int) -> bytes | None:
    """The bytes of a regular file of at most ``limit`` bytes, never following a link; else None."""
    data = read_head(path, limit + 1)
    return data if data is not None and len(data) <= limit else None


class Cache:
    """The results of finished cells of one code version, under ``root``.

    Only the sweep's parent process reads and writes it (workers return results; the parent stores
    them), so a cluster's workers need no shared disk.
    """

    def __init__(
        self, root: str | Path, *, code: str | None = None, keep_versions: int = KEEP_VERSIONS
    ) -> None:
        self.root = Path(root).expanduser().resolve()
        self.code = code if code is not None else code_version()
        if not _VERSION_DIR.match(self.code):
            raise ValueError(f"a code version is 16 hex digits, got {self.code!r}")
        self.folder = self.root / self.code
        self._prune(keep_versions)

    def path(self, experiment: str, key: str) -> Path:
        """Where the entry of ``key`` lives."""
        return self.folder / experiment / f"{key}.json"

    def get(self, experiment: str, key: str, identity: Mapping[str, Any]) -> dict[str, Any] | None:
        """The stored result of the cell, or None when there is none or it is damaged (see module)."""
        data = _read_small(self.path(experiment, key), MAX_ENTRY_BYTES)
        if data is None:
            return None
        try:
            entry = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            return None
        if not isinstance(entry, dict) or entry.get("format") != FORMAT or entry.get("key") != key:
            return None
        if entry.get("identity") != json.loads(canonical_json(dict(identity))):
            return None
        result = entry.get("result")
        return result if isinstance(result, dict) else None

    def put(
        self,
        experiment: str,
        key: str,
        identity: Mapping[str, Any],
        result: Mapping[str, Any],
        elapsed_s: float,
    ) -> Path | None:
        """Store a finished cell atomically; the entry's path, or None when it is larger than
        :data:`MAX_ENTRY_BYTES` (not stored; the sweep still returns the result). Raises OSError or
        AmosError when the folder cannot take it."""
        entry = {
            "format": FORMAT,
            "key": key,
            "identity": dict(identity),
            "result": dict(result),
            "elapsed_s": round(elapsed_s, 4),
        }
        data = json.dumps(entry, sort_keys=True, allow_nan=False).encode("utf-8")
        if len(data) > MAX_ENTRY_BYTES:
            return None
        target = self.path(experiment, key)
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = exclusive_temp(target)
        try:
            try:
                identity_of_tmp = inode_of(fd)
                view = memoryview(data)
                while view:
                    view = view[os.write(fd, view) :]
            finally:
                os.close(fd)
            replace_atomically(tmp, target, expected_inode=identity_of_tmp)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        return target

    def entries(self) -> int:
        """How many entries the current code version holds."""
        if not self.folder.is_dir():
            return 0
        return sum(1 for p in self.folder.glob("*/*.json") if _ENTRY.match(p.name))

    def _prune(self, keep: int) -> None:
        """Mark this version used (its folder's mtime) and remove all but the ``keep`` most recently
        used version folders; only entries and temporary files this module writes are removed."""
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            os.utime(self.folder)
            versions = [p for p in self.root.iterdir() if _VERSION_DIR.match(p.name) and p.is_dir()]
        except OSError:
            return
        versions.sort(key=lambda p: p.stat().st_mtime, reverse=True)
        for old in versions[max(1, keep) :]:
            if old == self.folder:
                continue
            for experiment in old.iterdir():
                if experiment.is_symlink() or not experiment.is_dir():
                    continue
                for f in experiment.iterdir():
                    if (_ENTRY.match(f.name) or _TEMP.match(f.name)) and not f.is_symlink() and f.is_file():
                        f.unlink(missing_ok=True)
                with contextlib.suppress(OSError):  # not empty: something else lives there
                    experiment.rmdir()
            with contextlib.suppress(OSError):  # not empty: something else lives there
                old.rmdir()


__all__ = [
    "FORMAT",
    "KEEP_VERSIONS",
    "MAX_ENTRY_BYTES",
    "Cache",
    "canonical_json",
    "cell_key",
    "code_version",
    "package_fingerprint",
]
