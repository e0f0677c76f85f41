"""Stage folders built under a temporary name and swapped in whole.

A stage writes into ``.NN_<name>.tmp-*`` beside its folder; when it has finished, the old
folder is renamed to ``NN_<name>.old``, the new one takes its name and the old one is removed.
A run killed at any point leaves either the previous complete folder or the new one (possibly
as ``.old`` + nothing): :func:`recover` finishes or undoes such a swap and removes temporary
folders before the stage is looked at again.

The result a stage hands on is stored in its folder in two files: ``result.npz`` holds every
numeric array of the result, each once, compressed (numpy's format, read with
``allow_pickle=False``), and ``result.pkl`` the small rest of the object graph, with names in
place of the arrays; reading it accepts only the project's, numpy's and pandas' classes and
their reconstructors. A result type may store less than it holds (``__getstate__``) when the
rest is cheaper to rebuild than to read: the ingest stage stores the input folder it read
(:class:`pipeline.stages.s01_ingest.IngestResult`), the align stage the transform only.
"""

from __future__ import annotations

import io
import pickle
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pipeline.errors import JumplabError
from pipeline.io.atomic import current_umask

if TYPE_CHECKING:
    import numpy as np


def recover(folder: Path) -> None:
    """Finish or undo a swap interrupted by a kill (see :func:`swap_in`)."""
    old = folder.with_name(folder.name + ".old")
    if old.exists():
        if folder.exists():
            shutil.rmtree(old)
        else:
            old.rename(folder)
    for tmp in folder.parent.glob(f".{folder.name}.tmp-*"):
        shutil.rmtree(tmp, ignore_errors=True)


def new_temporary(folder: Path) -> Path:
    """A fresh, empty temporary folder beside ``folder`` with ordinary permissions."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.tmp-", dir=folder.parent))
    tmp.chmod(0o777 & ~current_umask())  # mkdtemp makes 0700; outputs get ordinary permissions
    return tmp


def discard(tmp: Path) -> None:
    """Remove a temporary folder of a stage that did not finish."""
    shutil.rmtree(tmp, ignore_errors=True)


def swap_in(tmp: Path, folder: Path) -> None:
    """Replace ``folder`` (if any) by the finished ``tmp``."""
    old = folder.with_name(folder.name + ".old")
    if folder.exists():
        folder.rename(old)
    tmp.rename(folder)
    if old.exists():
        shutil.rmtree(old)


# -- stored results --------------------------------------------------------------------------

RESULT_FILE = "result.pkl"  # the result's object graph, every numeric array replaced by a name
ARRAYS_FILE = "result.npz"  # those arrays, each once, zlib-compressed, read without pickle

# Globals a stored result may name besides classes: the reconstructors numpy and pandas pickle
# their objects with. Anything else (functions, builtins like eval) is refused on reading.
_RECONSTRUCTORS = {
    ("copyreg", "_reconstructor"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "scalar"),
    ("numpy._core.numeric", "_frombuffer"),
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"),
    ("pandas._libs.arrays", "__pyx_unpickle_NDArrayBacked"),
    ("pandas._libs.internals", "_unpickle_block"),
    ("pandas.core.indexes.base", "_new_Index"),
}
_CLASS_MODULES = ("pipeline", "numpy", "pandas", "pathlib", "datetime", "collections")
_BUILTIN_CLASSES = {
    "bool", "bytearray", "bytes", "complex", "dict", "float", "frozenset", "int", "list",
    "object", "range", "set", "slice", "str", "tuple",
}  # fmt: skip


class _ResultPickler(pickle.Pickler):
    """Pickles the object graph with every plain numeric ndarray taken out (by identity, so an
    array referenced twice is stored once)."""

    def __init__(self, fh) -> None:
        import numpy as np

        super().__init__(fh, protocol=pickle.HIGHEST_PROTOCOL)
        self._ndarray = np.ndarray
        self.arrays: dict[str, np.ndarray] = {}
        self._names: dict[int, str] = {}

    def persistent_id(self, obj: Any) -> str | None:
        if type(obj) is not self._ndarray or obj.dtype.hasobject or obj.dtype.names:
            return None
        name = self._names.get(id(obj))
        if name is None:
            name = self._names[id(obj)] = f"a{len(self.arrays)}"
            self.arrays[name] = obj
        return name


class _ResultUnpickler(pickle.Unpickler):
    """Reads a :class:`_ResultPickler` graph: arrays from the ``.npz``, classes only from the
    project, numpy, pandas and the standard containers, and no other callable than their
    reconstructors."""

    def __init__(self, fh, arrays) -> None:
        super().__init__(fh)
        self._arrays = arrays
        self._loaded: dict[str, np.ndarray] = {}

    def persistent_load(self, pid: Any) -> np.ndarray:
        if pid not in self._loaded:  # an array referenced twice is one array again
            self._loaded[pid] = self._arrays[pid]
        return self._loaded[pid]

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _RECONSTRUCTORS:
            return super().find_class(module, name)
        top = module.split(".")[0]
        if (module == "builtins" and name in _BUILTIN_CLASSES) or top in _CLASS_MODULES:
            obj = super().find_class(module, name)
            if isinstance(obj, type):
                return obj
        raise pickle.UnpicklingError(f"a stored result may not name {module}.{name}")


def write_result(folder: Path, result: Any) -> None:
    """Store ``result`` in a (temporary) stage folder: :data:`RESULT_FILE` + :data:`ARRAYS_FILE`."""
    import numpy as np

    buffer = io.BytesIO()
    pickler = _ResultPickler(buffer)
    pickler.dump(result)
    (folder / RESULT_FILE).write_bytes(buffer.getvalue())
    np.savez_compressed(folder / ARRAYS_FILE, **pickler.arrays)


def is_complete(folder: Path) -> bool:
    """Whether ``folder`` holds both files of a stored result and the arrays file's index is
    readable (a truncated file is not: its zip directory is at the end). Cheap: reads no array."""
    try:
        if (folder / RESULT_FILE).stat().st_size == 0:
            return False
        with zipfile.ZipFile(folder / ARRAYS_FILE):
            return True
    except (OSError, zipfile.BadZipFile):
        return False


def read_result(folder: Path) -> Any:
    """The result stored by :func:`write_result` in ``folder``. Raises KeyError (its cause the
    reason) when it is missing or cannot be read."""
    import numpy as np

    try:
        with np.load(folder / ARRAYS_FILE, allow_pickle=False) as arrays:
            with open(folder / RESULT_FILE, "rb") as fh:
                return _ResultUnpickler(fh, arrays).load()
    except (OSError, ValueError, KeyError, EOFError, pickle.UnpicklingError, AttributeError,
            ImportError, JumplabError, zipfile.BadZipFile) as err:  # fmt: skip
        raise KeyError(str(folder)) from err


def load_result(folder: Path, hint: str = "") -> Any:
    """:func:`read_result`, with a result that cannot be read as one :class:`JumplabError`
    naming its file and the reason (``hint`` is appended, e.g. what to do)."""
    try:
        return read_result(folder)
    except KeyError as err:
        raise JumplabError(
            f"cannot read the stage result ({err.__cause__}){hint}", path=folder / RESULT_FILE
        ) from None
