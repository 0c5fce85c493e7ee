"""Checkpoint files: complete runner state, written atomically, the last good one kept.

Layout of a checkpoint folder::

    checkpoints/latest.npz     the newest complete state
    checkpoints/previous.npz   the one before it (the fallback if latest is damaged)

A file is an uncompressed ``.npz`` (a zip archive; every member carries a CRC-32): the arrays of
the state, each under ``a/<path>``, and ``meta``, the UTF-8 JSON of everything else with
``{"__array__": "<path>"}`` where an array was (Python ints of any size — RNG states — stay
exact; tuples are kept as ``{"__tuple__": [...]}``) plus a SHA-256 of the arrays' bytes.

Writing: a temporary file in the same folder, ``fsync``, then ``latest`` → ``previous`` and
the temporary → ``latest`` with :func:`os.replace` (atomic on POSIX), then ``fsync`` of the
folder.  A crash at any moment leaves at least one complete, valid file.  Reading tries
``latest``, then ``previous`` (with a warning naming what was wrong with ``latest``).
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

LATEST = "latest.npz"
PREVIOUS = "previous.npz"
FORMAT = 1


class CheckpointError(RuntimeError):
    """No readable checkpoint (missing, truncated or corrupted); the message says which file."""


def _flatten(value: Any, arrays: dict[str, np.ndarray], path: str) -> Any:
    if isinstance(value, np.ndarray):
        arrays[path] = value
        return {"__array__": path}
    if isinstance(value, dict):
        if "__array__" in value or "__tuple__" in value:
            raise ValueError(f"checkpoint state may not use the reserved keys at {path!r}")
        return {str(k): _flatten(v, arrays, f"{path}/{k}") for k, v in value.items()}
    if isinstance(value, tuple):
        return {"__tuple__": [_flatten(v, arrays, f"{path}/{i}") for i, v in enumerate(value)]}
    if isinstance(value, list):
        return [_flatten(v, arrays, f"{path}/{i}") for i, v in enumerate(value)]
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"cannot write {type(value).__name__} at {path!r} to a checkpoint")


def _unflatten(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(value, dict):
        if "__array__" in value:
            return arrays[value["__array__"]]
        if "__tuple__" in value:
            return tuple(_unflatten(v, arrays) for v in value["__tuple__"])
        return {k: _unflatten(v, arrays) for k, v in value.items()}
    if isinstance(value, list):
        return [_unflatten(v, arrays) for v in value]
    return value


def _digest(arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256()
    for key in sorted(arrays):
        array = np.ascontiguousarray(arrays[key])
        digest.update(f"{key}:{array.dtype.str}:{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def encode_state(state: dict[str, Any]) -> dict[str, np.ndarray]:
    """The members of a checkpoint file: ``meta`` (JSON bytes) and ``a/<path>`` arrays."""
    arrays: dict[str, np.ndarray] = {}
    tree = _flatten(state, arrays, "")
    meta = {"format": FORMAT, "state": tree, "sha256": _digest(arrays)}
    text = json.dumps(meta, allow_nan=True).encode("utf-8")
    members = {f"a{key}": value for key, value in arrays.items()}
    members["meta"] = np.frombuffer(text, dtype=np.uint8)
    return members


def decode_state(members: dict[str, np.ndarray]) -> dict[str, Any]:
    """Inverse of :func:`encode_state`; raises ``ValueError`` if the content is inconsistent."""
    if "meta" not in members:
        raise ValueError("no 'meta' member")
    meta = json.loads(members["meta"].tobytes().decode("utf-8"))
    if meta.get("format") != FORMAT:
        raise ValueError(f"unknown checkpoint format {meta.get('format')!r} (expected {FORMAT})")
    arrays = {key[1:]: value for key, value in members.items() if key != "meta"}
    if _digest(arrays) != meta["sha256"]:
        raise ValueError("checksum mismatch (the file's arrays are not the ones written)")
    state: dict[str, Any] = _unflatten(meta["state"], arrays)
    return state


def _fsync_directory(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def save_checkpoint(directory: str | Path, state: dict[str, Any]) -> Path:
    """Write ``state`` atomically as ``directory/latest.npz``, keeping the old one as
    ``previous.npz``; returns the path of the new file."""
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    members = encode_state(state)
    temporary = folder / f".{LATEST}.{os.getpid()}.tmp"
    try:
        with temporary.open("wb") as handle:
            np.savez(handle, **members)  # type: ignore[arg-type]
            handle.flush()
            os.fsync(handle.fileno())
        latest = folder / LATEST
        if latest.exists():
            os.replace(latest, folder / PREVIOUS)
        os.replace(temporary, latest)
    finally:
        if temporary.exists():
            temporary.unlink()
    _fsync_directory(folder)
    return folder / LATEST


def read_checkpoint_file(path: str | Path) -> dict[str, Any]:
    """Read one checkpoint file; :class:`CheckpointError` says what is wrong with it."""
    file = Path(path)
    try:
        with np.load(file, allow_pickle=False) as data:
            members = {key: data[key] for key in data.files}
        return decode_state(members)
    except FileNotFoundError as error:
        raise CheckpointError(f"checkpoint {str(file)!r} does not exist") from error
    except (zipfile.BadZipFile, ValueError, KeyError, OSError, EOFError) as error:
        raise CheckpointError(
            f"checkpoint {str(file)!r} is truncated or corrupted: {error}"
        ) from error


def load_checkpoint(directory: str | Path) -> tuple[dict[str, Any], Path]:
    """The newest good state in ``directory`` and the file it came from.

    Tries ``latest.npz``, then ``previous.npz`` (warning, with the reason, when it falls back);
    raises :class:`CheckpointError` naming both files if neither is readable.
    """
    folder = Path(directory)
    errors: list[str] = []
    for name in (LATEST, PREVIOUS):
        path = folder / name
        if not path.exists():
            errors.append(f"{str(path)!r} does not exist")
            continue
        try:
            state = read_checkpoint_file(path)
        except CheckpointError as error:
            errors.append(str(error))
            continue
        if errors and name == PREVIOUS:
            warnings.warn(
                f"{errors[0]}; resuming from the previous checkpoint {str(path)!r}",
                RuntimeWarning,
                stacklevel=2,
            )
        return state, path
    raise CheckpointError(f"no usable checkpoint in {str(folder)!r}: " + "; ".join(errors))
