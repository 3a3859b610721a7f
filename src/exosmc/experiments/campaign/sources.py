"""What a campaign's rows were computed from: the files it names and exosmc's own source, by
content digest, so that a resumed campaign cannot silently mix code versions.

A campaign stores, when it starts, the SHA-256 of every file it names (the robot file, each
controller and outside part given as ``file.py:Class``) and of exosmc's source (every ``.py``
and data file of the installed package: an editable install keeps its version number while its
code changes). ``--resume`` computes them again: a file changed or gone is refused, naming it,
unless the user accepts the change (``--accept-changes``), which is then recorded in the store.

References to files are made absolute when the campaign is created, so that ``--resume``,
``--export`` and ``--only`` work from any directory.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from exosmc.control.registry import is_reference
from exosmc.files import file_digest

#: The key of exosmc's own source among a campaign's digests.
PACKAGE = "exosmc source"
#: What a package's source is made of (compiled caches and bytecode are not).
_SOURCE_SUFFIXES = (".py", ".toml", ".urdf", ".xml", ".json", ".csv", ".html", ".css", ".js")


@functools.lru_cache(maxsize=1)
def package_digest() -> str:
    """SHA-256 over exosmc's installed source files (their paths and bytes), hex; once per process."""
    root = Path(__file__).resolve().parents[2]  # .../exosmc
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file() and p.suffix in _SOURCE_SUFFIXES
                       and "__pycache__" not in p.parts):
        digest.update(str(path.relative_to(root)).encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()


def _file_of(ref: str) -> Path | None:
    """The file a ``file.py:Class`` reference names (None for a registered name or a module)."""
    if not is_reference(ref):
        return None
    source = ref.rpartition(":")[0]
    if source.endswith(".py") or "/" in source or "\\" in source:
        return Path(source).expanduser()
    return None


def absolute_reference(ref: str) -> str:
    """``ref`` with its file made absolute (resolved from this directory); other references as given."""
    path = _file_of(ref)
    return ref if path is None else f"{path.resolve()}:{ref.rpartition(':')[2]}"


def absolute_kinds(tree):
    """A copy of a configuration document with every ``kind = "file.py:Class"`` made absolute."""
    if isinstance(tree, dict):
        return {key: (absolute_reference(value) if key == "kind" and isinstance(value, str) else absolute_kinds(value))
                for key, value in tree.items()}
    if isinstance(tree, list):
        return [absolute_kinds(value) for value in tree]
    return tree


def _kinds(tree) -> list[str]:
    if isinstance(tree, dict):
        return [v for k, v in tree.items() if k == "kind" and isinstance(v, str)] + \
            [ref for v in tree.values() for ref in _kinds(v)]
    if isinstance(tree, list):
        return [ref for v in tree for ref in _kinds(v)]
    return []


def named_files(record: dict) -> list[str]:
    """Every file a campaign's record names: its robot file and the files of its controllers and
    outside components (absolute paths, in a stable order)."""
    files = []
    robot = record["document"].get("robot", {}).get("file")
    if isinstance(robot, str):
        files.append(str(Path(robot).expanduser().resolve()))
    for ref in [*record["controllers"], *_kinds(record["document"])]:
        path = _file_of(ref)
        if path is not None:
            files.append(str(path.resolve()))
    return sorted(set(files))


def digests(record: dict) -> dict[str, str]:
    """``{file: SHA-256}`` of every file :func:`named_files` lists (``"missing"`` for one that is
    gone), and exosmc's source under :data:`PACKAGE`."""
    found = {}
    for name in named_files(record):
        try:
            found[name] = file_digest(name)
        except OSError:
            found[name] = "missing"
    found[PACKAGE] = package_digest()
    return found


def changes(stored: dict, now: dict) -> list[str]:
    """What differs between two :func:`digests`, each as words for a message (empty: nothing)."""
    said = []
    for name in sorted(set(stored) | set(now)):
        before, after = stored.get(name), now.get(name)
        if before == after:
            continue
        if name == PACKAGE:
            said.append("exosmc's own source changed (another version, or an edited install)")
        elif after == "missing" or after is None:
            said.append(f"{name} is gone")
        elif before is None or before == "missing":
            said.append(f"{name} is new to the campaign")
        else:
            said.append(f"{name} changed")
    return said


__all__ = ["PACKAGE", "absolute_kinds", "absolute_reference", "changes", "digests", "named_files", "package_digest"]
