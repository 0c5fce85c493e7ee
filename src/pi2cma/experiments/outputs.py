"""The result folder of an experiment (DESIGN.md "Output contract")."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .config import ExperimentConfig, parse_config
from .toml_io import ConfigError, read_toml, write_toml

CONFIG_FILE = "config.toml"
HISTORY_FILE = "history.npz"
SUMMARY_FILE = "summary.json"


def write_config(out_dir: Path, config: ExperimentConfig, header: str = "") -> Path:
    """``config.toml``: the fully resolved configuration; ``pi2cma run --config`` reruns it."""
    return write_toml(out_dir / CONFIG_FILE, config.to_dict(), header=header)


def write_history(out_dir: Path, history: dict[str, np.ndarray]) -> Path:
    path = out_dir / HISTORY_FILE
    arrays: dict[str, Any] = dict(history)
    np.savez_compressed(path, **arrays)
    return path


def write_summary(out_dir: Path, summary: dict[str, Any]) -> Path:
    path = out_dir / SUMMARY_FILE
    path.write_text(json.dumps(summary, indent=2, default=json_default) + "\n", encoding="utf-8")
    return path


def json_default(value: Any) -> Any:
    """``json.dumps(default=...)`` for numpy scalars and arrays."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def read_results(out_dir: str | Path) -> tuple[ExperimentConfig, dict[str, np.ndarray]]:
    """Read ``config.toml`` and ``history.npz`` of a result folder."""
    folder = Path(out_dir)
    for name in (CONFIG_FILE, HISTORY_FILE):
        if not (folder / name).is_file():
            raise ConfigError(f"{str(folder)!r} is not a result folder: {name} is missing")
    config = parse_config(read_toml(folder / CONFIG_FILE))
    with np.load(folder / HISTORY_FILE) as data:
        history = {key: data[key] for key in data.files}
    return config, history
