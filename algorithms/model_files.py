"""Versioned model files: ``.npz`` archives of arrays plus a JSON header, no pickle.

One writer and one reader for the trained models of the testbed (the dense segmenter of
chapter 4, method B's pixel classifier of chapter 5): the file is written to a temporary name
beside the target and renamed onto it, so a reader never sees half a model; on reading, a
missing file, a file that is not such an archive, another format or another version each give a
:class:`~algorithms.errors.ValidationError` naming the file.
"""

from __future__ import annotations

import json
import os
import secrets
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from algorithms.errors import ValidationError

__all__ = ["load_npz_model", "npz_model_format", "save_npz_model"]


def save_npz_model(path: str | os.PathLike[str], header: Mapping,
                   arrays: Mapping[str, NDArray]) -> Path:
    """Write ``header`` (JSON) and ``arrays`` to ``path`` atomically; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    while True:  # like mkstemp, but created with the umask's mode (mkstemp's is 0600)
        tmp = str(path.parent / f".{path.stem}.{secrets.token_hex(4)}.part.npz")
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            break
        except FileExistsError:
            continue
    try:
        # mypy matches **arrays against savez_compressed's allow_pickle: bool; keys are names
        np.savez_compressed(tmp, header=np.array(json.dumps(dict(header))),
                            **arrays)  # type: ignore[arg-type]
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def npz_model_format(path: str | os.PathLike[str]) -> str | None:
    """The ``format`` of the model file ``path`` wrote by :func:`save_npz_model`, else None.

    None for anything that is not such a model (another ``.npz``, a text file, a folder).
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
    except Exception:  # noqa: BLE001 - anything unreadable is not such a model
        return None
    fmt = header.get("format") if isinstance(header, dict) else None
    return fmt if isinstance(fmt, str) else None


def load_npz_model(path: str | os.PathLike[str], names: Sequence[str], *, model_format: str,
                   version: int, what: str, optional: Sequence[str] = ()
                   ) -> tuple[dict, dict[str, NDArray]]:
    """Read a file written by :func:`save_npz_model`: its header and the arrays ``names``.

    ``optional`` names arrays returned only where the file holds them. ``what`` completes the
    message for a file that is not such a model ("not a {what}").
    """
    path = Path(path)
    if path.is_dir():
        raise ValidationError(f"{path}: is a folder; expected a {what} (.npz file)")
    if path.is_file() and not zipfile.is_zipfile(path):
        raise ValidationError(f"{path}: not a {what} (not a .npz zip archive)")
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            arrays = {k: z[k] for k in names}
            arrays.update({k: z[k] for k in optional if k in z.files})
    except FileNotFoundError:
        raise ValidationError(f"{path}: no such model file") from None
    except KeyError as exc:
        raise ValidationError(f"{path}: not a {what} (no array {exc})") from None
    except Exception as exc:  # noqa: BLE001 - numpy and zipfile raise assorted types on damage
        # (BadZipFile, zlib.error, EOFError, tokenize.TokenError from a damaged array header)
        raise ValidationError(f"{path}: not a {what} ({type(exc).__name__}: {exc})") from None
    if not isinstance(header, dict) or header.get("format") != model_format:
        got = header.get("format") if isinstance(header, dict) else None
        raise ValidationError(f"{path}: format {got!r}, expected {model_format!r}")
    if header.get("version") != version:
        raise ValidationError(f"{path}: model version {header.get('version')}, this testbed "
                              f"reads version {version}; retrain the model")
    return header, arrays
