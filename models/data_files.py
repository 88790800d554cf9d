"""Reading a plant's parameter file: a shipped set by name or a YAML file by path, with its keys checked."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from workbench.models.errors import DataFormatError, did_you_mean

__all__ = ["read_parameter_file"]


def read_parameter_file(folder: str, name_or_path: str | Path, keys: frozenset[str], what: str) -> dict[str, Any]:
    """The mapping stored in a parameter file, with exactly the keys ``keys``.

    Parameters
    ----------
    folder : str
        Folder of the shipped sets under ``models/data`` (each ``<name>.yml``).
    name_or_path : str or Path
        A shipped set's name, or the path of a YAML file.
    keys : frozenset of str
        The keys the file must have, no more and no fewer.
    what : str
        What the file holds, for the messages (``"parameter file"``).

    Raises
    ------
    DataFormatError
        No such set or file (the message lists the shipped sets), not YAML, not a mapping, or missing / unknown
        keys.
    """
    shipped_dir = resources.files("workbench.models").joinpath("data").joinpath(folder)
    shipped = {Path(p.name).stem: p for p in shipped_dir.iterdir() if p.name.endswith(".yml")}
    if str(name_or_path) in shipped:
        text, source = shipped[str(name_or_path)].read_text(), f"{folder}/{name_or_path}"
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise DataFormatError(
                f"no {what} {str(name_or_path)!r}: give a path to a YAML file or one of "
                f"{', '.join(sorted(shipped))}" + did_you_mean(str(name_or_path), shipped)
            )
        text, source = path.read_text(), str(path)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise DataFormatError(f"{source}: not valid YAML ({exc})") from exc
    if not isinstance(data, dict):
        raise DataFormatError(f"{source}: expected a mapping of parameter names to numbers")
    missing, unknown = sorted(keys - data.keys()), sorted(data.keys() - keys)
    if missing or unknown:
        raise DataFormatError(f"{source}: missing keys {missing}, unknown keys {unknown}")
    return data
