"""Loading the field's pickle formats without running arbitrary code.

PHC and GMR motion files are pickles; a pickle can execute any code on load. These
loaders allow only the classes that motion files consist of (numpy arrays, dtypes,
builtin containers and scalars) and refuse everything else with a clear error.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path
from typing import Any

ALLOWED = {
    ("builtins", "dict"), ("builtins", "list"), ("builtins", "tuple"), ("builtins", "set"),
    ("builtins", "frozenset"), ("builtins", "int"), ("builtins", "float"), ("builtins", "complex"),
    ("builtins", "str"), ("builtins", "bytes"), ("builtins", "bool"), ("builtins", "slice"),
    ("collections", "OrderedDict"), ("collections", "defaultdict"),
    ("numpy", "ndarray"), ("numpy", "dtype"), ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"), ("numpy.core.numeric", "_frombuffer"),
    ("numpy._core.numeric", "_frombuffer"),
    ("joblib.numpy_pickle", "NumpyArrayWrapper"), ("joblib.numpy_pickle_compat", "NDArrayWrapper"),
}
NUMPY_DTYPE_MODULES = ("numpy", "numpy.dtypes")


class UnsafePickleError(pickle.UnpicklingError):
    pass


def _check(module: str, name: str) -> None:
    if (module, name) in ALLOWED or (module in NUMPY_DTYPE_MODULES and name.endswith("DType")):
        return
    if module == "numpy" and name in {"float64", "float32", "int64", "int32", "bool_", "uint8", "int16"}:
        return
    raise UnsafePickleError(f"refusing to load {module}.{name}: motion pickles hold only arrays and scalars")


class _SafeUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        _check(module, name)
        return super().find_class(module, name)


def load_pickle(path: Path) -> Any:
    with open(path, "rb") as fh:
        return _SafeUnpickler(io.BufferedReader(fh)).load()  # type: ignore[arg-type]


def load_joblib(path: Path) -> Any:
    """``joblib.load`` with the same class allow-list."""
    from joblib import numpy_pickle

    class SafeNumpyUnpickler(numpy_pickle.NumpyUnpickler):
        def find_class(self, module: str, name: str) -> Any:
            _check(module, name)
            return super().find_class(module, name)

    original = numpy_pickle.NumpyUnpickler
    numpy_pickle.NumpyUnpickler = SafeNumpyUnpickler  # type: ignore[misc]
    try:
        return numpy_pickle.load(path)
    finally:
        numpy_pickle.NumpyUnpickler = original  # type: ignore[misc]
