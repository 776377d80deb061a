"""Loaders for files from strangers: plain arrays and containers only, never code.

Motion files come from dataset mirrors, collaborators and the web. A pickle can run any code
while it loads, and ``.npz``, ``.pt`` and ``.pkl`` files can all carry one. Every reader of such
a file goes through this module:

- :func:`load_npz` — ``np.load(..., allow_pickle=False)``: numeric, bool and text arrays only;
  an object array (a pickle inside the archive) is refused, or left out where the caller says a
  field may be dropped;
- :func:`load_torch` — ``torch.load(..., weights_only=True)``: tensors and plain containers only;
- :func:`load_pickle` — a restricted unpickler that builds only numpy arrays of plain dtypes and
  plain Python containers (see :class:`PlainUnpickler`); for body model files also scipy CSC / CSR
  matrices, kept as their plain arrays (:class:`SparseMatrixState`, :func:`sparse_to_dense`).

The unpickler subclasses the standard library's pure-Python ``pickle._Unpickler``: the C
unpickler lets a subclass restrict ``find_class`` only, while this one also restricts the opcodes
that call or set state (``REDUCE``, ``NEWOBJ``, ``BUILD``), where crafted arguments to allowed
numpy functions would otherwise reach numpy.

Each refusal is an :class:`~wmlabel.errors.InputError` naming the file and what was refused;
nothing from the file has run by then.
"""

from __future__ import annotations

import _compat_pickle
import collections
import io
import pickle
import re
import struct
import warnings
import zipfile
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from wmlabel.errors import InputError

PLAIN_KINDS = "biufcSU"  # bool, ints, floats, complex, bytes, unicode: no objects, no raw void records
_PICKLE_HINT = "pickles are never loaded from data files"


def _npz_header_problem(path: Path) -> str | None:
    """Why ``path`` is not an .npz archive, judged from its first bytes (None when it may be one)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    if not head:
        return "is empty (0 bytes)"
    if head.startswith(b"\x93NUMPY"):
        return "is a single .npy array, not an .npz archive of named fields"
    if head[:1] == b"\x80" or head[:1] in (b"(", b"}", b"]"):
        return f"is a pickle, not an .npz archive; {_PICKLE_HINT}"
    if not head.startswith(b"PK"):
        return "is not an .npz archive (not a zip file)"
    return None


def load_npz(path: str | Path, plain_fields: Iterable[str] | None = None) -> tuple[dict[str, np.ndarray], list[str]]:
    """Every field of an ``.npz`` archive as a plain array, read without pickle.

    Returns ``(fields, dropped)``. With ``plain_fields`` None every field must be a plain array;
    otherwise only those named must be, and any other field that holds Python objects is left
    unread (its pickle never runs) and listed in ``dropped``. An object field that must be plain,
    a pickle or a single ``.npy`` under an ``.npz`` name, a truncated archive or a damaged member is
    an InputError naming the file (and the field).
    """
    path = Path(path)
    problem = _npz_header_problem(path)
    if problem:
        raise InputError(problem, path)
    must = None if plain_fields is None else set(plain_fields)
    fields: dict[str, np.ndarray] = {}
    dropped: list[str] = []
    try:
        archive = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"is not a readable .npz archive ({type(exc).__name__}: {str(exc)[:120]})", path) from None
    if not isinstance(archive, np.lib.npyio.NpzFile):  # np.load sniffs content, not the name
        raise InputError("is not an .npz archive of named fields", path)
    with archive:
        for key in archive.files:
            try:
                value = archive[key]
            except ValueError as exc:
                if "allow_pickle" not in str(exc) and "pickled" not in str(exc):
                    raise InputError(f"field '{key}' is unreadable ({str(exc)[:120]})", path) from None
                if must is not None and key not in must:
                    dropped.append(key)
                    continue
                raise InputError(
                    f"field '{key}' holds Python objects (a pickle); only plain numeric and text arrays "
                    f"are read and {_PICKLE_HINT}",
                    path,
                ) from None
            except (OSError, EOFError, zipfile.BadZipFile, MemoryError) as exc:
                raise InputError(
                    f"field '{key}' is unreadable ({type(exc).__name__}: {str(exc)[:120]})", path
                ) from None
            fields[key] = value
    return fields, dropped


_TORCH_LEGACY_MAGIC = b"\x80\x02\x8a\x0a\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8\x50\x19"  # pickled magic number


def _torch_header_problem(path: Path) -> str | None:
    """Why ``path`` is no ``torch.save`` file, from its first bytes (None: a zip archive or the legacy format)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(_TORCH_LEGACY_MAGIC))
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    if not head:
        return "is empty (0 bytes)"
    if head.startswith(b"PK") or head == _TORCH_LEGACY_MAGIC:
        return None
    if head.startswith(b"\x93NUMPY"):
        return "is a single .npy array, not a torch.save file"
    if head[:1] in (b"\x80", b"(", b"}", b"]"):
        return f"is a plain pickle, not a torch.save file; {_PICKLE_HINT}"
    return "is not a torch.save file (neither a zip archive nor the legacy format)"


def load_torch(path: str | Path, *, what: str = "torch file", device: str = "cpu"):
    """A ``.pt`` / ``.pth`` file (a ``what``: "GVHMR file", "WM checkpoint", ...) read with
    ``torch.load(weights_only=True)`` onto ``device``: tensors, numbers, strings and plain containers; a file
    that needs any other class is refused unrun."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise InputError(f"is a folder, not a {what}" if path.is_dir() else f"{what} not found", path)
    problem = _torch_header_problem(path)
    if problem:
        raise InputError(problem, path)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Detected pickle protocol", category=UserWarning)
            return torch.load(path, map_location=device, weights_only=True)
    except pickle.UnpicklingError as exc:
        # torch names the refused global as "Unsupported global: GLOBAL mod.name" (a module it allows but a name it
        # does not) or "unsupported GLOBAL mod.name whose module mod is blocked" (os, subprocess, builtins.exec ...)
        found = re.search(r"unsupported (?:global: )?GLOBAL ([\w.]+)", str(exc), re.IGNORECASE)
        if found:
            raise InputError(
                f"holds a Python object of type '{found.group(1)}', not only tensors; refused unrun "
                "(torch.load weights_only=True reads tensors and plain containers)",
                path,
            ) from None
        raise InputError(f"is not a readable torch file of tensors ({_torch_refusal(str(exc))})", path) from None
    except Exception as exc:  # weights_only: nothing from the file ran; torch raises many types for damaged files
        raise InputError(
            f"is not a readable torch file ({type(exc).__name__}: {_first_line(str(exc))})", path
        ) from None


def _torch_refusal(text: str) -> str:
    """What torch's weights-only unpickler refused, without its boilerplate about the ``weights_only`` default."""
    detail = re.search(r"WeightsUnpickler error:\s*(.+?)(?:\n\n|$)", text, re.DOTALL)
    own = [p for p in re.split(r"\n\s*\n", text) if p.strip() and not p.startswith(("Weights only", "Check the doc"))]
    return _first_line(detail.group(1) if detail else own[0] if own else text)


def _first_line(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[0][:120] if lines else "no detail"


# ---------------------------------------------------------------------------- restricted pickle


def _plain_dtype(*args) -> np.dtype:
    dt = np.dtype(*args)
    if dt.hasobject or dt.kind not in PLAIN_KINDS or dt.fields is not None or dt.subdtype is not None:
        raise pickle.UnpicklingError(f"refusing dtype {dt}: only plain numeric and text arrays are read")
    return dt


def _checked(dt) -> np.dtype:
    if not isinstance(dt, np.dtype):
        raise pickle.UnpicklingError(f"refusing an array whose dtype is a {type(dt).__name__}")
    return _plain_dtype(dt)


def _numpy_core():
    try:
        from numpy import _core as core  # numpy 2
    except ImportError:  # numpy 1
        from numpy import core
    return core


def _reconstruct(subtype, shape, typecode):
    if subtype is not _NdarrayClass:
        raise pickle.UnpicklingError("refusing to rebuild anything but a plain numpy.ndarray")
    return np.ndarray.__new__(np.ndarray, shape, typecode)


def _scalar(dtype, data=None):
    scalar = _numpy_core().multiarray.scalar
    return scalar(_checked(dtype), data) if data is not None else scalar(_checked(dtype))


def _frombuffer(buf, dtype, shape, order):
    return _numpy_core().numeric._frombuffer(buf, _checked(dtype), shape, order)


def _ndarray(shape, dtype=float, buffer=None, offset=0, strides=None, order=None):
    return np.ndarray(shape, _plain_dtype(dtype), buffer, offset, strides, order)


def _latin1_bytes(text, encoding="latin1"):
    if encoding not in ("latin1", "latin-1"):
        raise pickle.UnpicklingError(f"refusing _codecs.encode with encoding {encoding!r}")
    return text.encode("latin1")


# The globals a numpy pickle (numpy 1 or 2, either pickle protocol) names, mapped to checked stand-ins.
_GLOBALS = {
    ("numpy", "ndarray"): np.ndarray,  # only as _reconstruct's subtype or through NEWOBJ; REDUCE gets _ndarray
    ("numpy", "dtype"): _plain_dtype,
    ("numpy._core.multiarray", "_reconstruct"): _reconstruct,
    ("numpy.core.multiarray", "_reconstruct"): _reconstruct,
    ("numpy._core.multiarray", "scalar"): _scalar,
    ("numpy.core.multiarray", "scalar"): _scalar,
    ("numpy._core.numeric", "_frombuffer"): _frombuffer,
    ("numpy.core.numeric", "_frombuffer"): _frombuffer,
    ("builtins", "bytearray"): bytearray,
    ("_codecs", "encode"): _latin1_bytes,  # how pickle protocols 0-2 write bytes
    ("collections", "OrderedDict"): collections.OrderedDict,
}
_LEAVES = (str, bytes, bytearray, int, float, complex, bool, type(None))
_CALLABLE = set(_GLOBALS.values()) - {np.ndarray}


class SparseMatrixState:
    """What a pickled ``scipy.sparse`` CSC / CSR matrix holds (its attribute dict: ``data``,
    ``indices``, ``indptr``, ``_shape``), kept as plain data: the scipy object is never built from
    the pickle (see :func:`sparse_to_dense`)."""

    def __init__(self, fmt: str):
        self.format = fmt
        self.state: dict = {}


class _SparseClass:
    """Handed out for ``scipy.sparse.csc_matrix`` / ``csr_matrix`` when sparse matrices are allowed."""

    def __init__(self, fmt: str):
        self.format = fmt


_SPARSE_GLOBALS = {
    (module, f"{fmt}_matrix"): fmt
    for fmt in ("csc", "csr")
    for module in (f"scipy.sparse._{fmt}", f"scipy.sparse.{fmt}", "scipy.sparse")
}


def _reconstructor(cls, base, state):
    """``copyreg._reconstructor`` (protocol 0-1 objects), for the sparse stand-in only."""
    if not isinstance(cls, _SparseClass) or base is not object or state is not None:
        raise pickle.UnpicklingError("refusing copyreg._reconstructor for anything but a sparse matrix")
    return SparseMatrixState(cls.format)


class PlainUnpickler(pickle._Unpickler):
    """An unpickler that builds only numpy arrays of plain dtypes and plain containers.

    ``find_class`` knows the handful of globals numpy's own pickles name and hands out checked
    stand-ins (a dtype must be plain numeric or text; ``_reconstruct`` builds only a base
    ``ndarray``). The pure-Python unpickler is used so that ``BUILD`` (``__setstate__``) can be
    limited too: it may set an array's shape, plain dtype and bytes and a dtype's byte order, and
    nothing else — so no crafted state (object flags, record fields) reaches numpy.
    """

    dispatch = dict(pickle._Unpickler.dispatch)

    def __init__(self, file, sparse: bool = False):
        # latin1: Python 2 pickles (SMPL model files) store array bytes as str; numpy reads them back so
        super().__init__(file, encoding="latin1")
        self.sparse = sparse

    def find_class(self, module, name):
        if self.proto < 3 and self.fix_imports:  # Python 2 names in protocol 0-2 pickles, as pickle maps them
            if (module, name) in _compat_pickle.NAME_MAPPING:
                module, name = _compat_pickle.NAME_MAPPING[(module, name)]
            elif module in _compat_pickle.IMPORT_MAPPING:
                module = _compat_pickle.IMPORT_MAPPING[module]
        if self.sparse and (module, name) in _SPARSE_GLOBALS:
            return _SparseClass(_SPARSE_GLOBALS[(module, name)])
        if self.sparse and (module, name) == ("copyreg", "_reconstructor"):
            return _reconstructor
        if (module, name) not in _GLOBALS:
            raise pickle.UnpicklingError(
                f"refusing to load {module}.{name}: only numpy arrays and plain containers are read"
            )
        target = _GLOBALS[(module, name)]
        return _NdarrayClass if target is np.ndarray else target

    def load_reduce(self):
        args = self.stack.pop()
        func = self.stack[-1]
        if func is _NdarrayClass:
            func = _ndarray
        elif func not in _CALLABLE and func is not _reconstructor:
            raise pickle.UnpicklingError(f"refusing to call a {type(func).__name__}")
        self.stack[-1] = func(*args)

    def load_newobj(self):
        args = self.stack.pop()
        cls = self.stack.pop()
        if cls is _NdarrayClass:
            self.append(_ndarray(*args))
        elif isinstance(cls, _SparseClass):
            self.append(SparseMatrixState(cls.format))
        elif cls in (bytearray, collections.OrderedDict):
            self.append(cls.__new__(cls, *args))
        else:
            raise pickle.UnpicklingError(f"refusing to create a {getattr(cls, '__name__', type(cls).__name__)}")

    def load_build(self):
        state = self.stack.pop()
        inst = self.stack[-1]
        if type(inst) is np.ndarray:
            if not (isinstance(state, tuple) and len(state) == 5 and isinstance(state[4], (bytes, bytearray, str))):
                raise pickle.UnpicklingError(
                    "refusing an array state that is not (version, shape, dtype, order, bytes)"
                )
            _checked(state[2])
            inst.__setstate__(state)
        elif isinstance(inst, np.dtype):
            own = inst.__reduce__()[2]
            ok = isinstance(state, tuple) and len(state) == len(own) and state[1] in ("<", ">", "|", "=")
            if not ok or any(a != b for i, (a, b) in enumerate(zip(state, own, strict=True)) if i != 1):
                raise pickle.UnpicklingError(f"refusing a crafted state for dtype {inst}")
            inst.__setstate__(state)
        elif isinstance(inst, SparseMatrixState):
            if isinstance(state, tuple) and len(state) == 2 and state[1] is None:  # (dict, slots)
                state = state[0]
            if not isinstance(state, dict) or not all(isinstance(k, str) for k in state):
                raise pickle.UnpicklingError("refusing a sparse matrix state that is not a dict of fields")
            inst.state = dict(state)
        else:
            raise pickle.UnpicklingError(f"refusing to set the state of a {type(inst).__name__}")

    def load_newobj_ex(self):
        raise pickle.UnpicklingError("refusing the NEWOBJ_EX opcode: only numpy arrays and plain containers are read")

    def load_inst(self):
        raise pickle.UnpicklingError("refusing the INST opcode: only numpy arrays and plain containers are read")

    def load_obj(self):
        raise pickle.UnpicklingError("refusing the OBJ opcode: only numpy arrays and plain containers are read")

    dispatch[pickle.REDUCE[0]] = load_reduce
    dispatch[pickle.NEWOBJ[0]] = load_newobj
    dispatch[pickle.NEWOBJ_EX[0]] = load_newobj_ex
    dispatch[pickle.BUILD[0]] = load_build
    dispatch[pickle.INST[0]] = load_inst
    dispatch[pickle.OBJ[0]] = load_obj


class _NdarrayClass:
    """Marker handed out for ``numpy.ndarray``: ``_reconstruct`` gets the real class, a call gets
    :func:`_ndarray` (dtype checked)."""


def _check_plain(obj, path: Path) -> None:
    """Every object in the loaded structure is a plain container, a plain leaf or a plain-dtype array."""
    seen: set[int] = set()
    todo = [obj]
    while todo:
        o = todo.pop()
        if id(o) in seen:
            continue
        seen.add(id(o))
        if isinstance(o, (np.ndarray, np.generic)):
            if o.dtype.hasobject or o.dtype.kind not in PLAIN_KINDS:
                raise InputError(
                    f"holds an array of dtype {o.dtype}; only plain numeric and text arrays are read", path
                )
        elif isinstance(o, SparseMatrixState):
            todo.append(o.state)
        elif isinstance(o, dict):
            todo.extend(o.keys())
            todo.extend(o.values())
        elif isinstance(o, (list, tuple, set, frozenset)):
            todo.extend(o)
        elif not isinstance(o, _LEAVES):
            raise InputError(f"holds a {type(o).__name__}; only numpy arrays and plain containers are read", path)


def load_pickle(path: str | Path, sparse: bool = False):
    """A pickle file read with :class:`PlainUnpickler`; InputError naming the file for anything else.
    With ``sparse`` scipy CSC / CSR matrices come back as :class:`SparseMatrixState`."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError("file not found", path) from None
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror or exc})", path) from None
    try:
        obj = PlainUnpickler(io.BytesIO(data), sparse=sparse).load()
    except pickle.UnpicklingError as exc:
        if str(exc).startswith("invalid load key"):
            raise InputError(f"is not a pickle file ({exc})", path) from None
        raise InputError(f"not a plain pickle of arrays ({str(exc)[:160]})", path) from None
    except (
        EOFError,
        ValueError,
        TypeError,
        AttributeError,
        ImportError,
        IndexError,
        KeyError,
        MemoryError,
        RecursionError,
        OverflowError,
        struct.error,
    ) as exc:
        raise InputError(f"not a readable pickle ({type(exc).__name__}: {str(exc)[:120]})", path) from None
    _check_plain(obj, path)
    return obj


def sparse_to_dense(m: SparseMatrixState, name: str, path: Path) -> np.ndarray:
    """A dense float64 array of a pickled CSC / CSR matrix, its index arrays checked in full
    (``check_format(full_check=True)``) before scipy touches them."""
    import scipy.sparse

    st = m.state
    shape = st.get("_shape", st.get("shape"))
    try:
        data, indices, indptr = (np.asarray(st[k]) for k in ("data", "indices", "indptr"))
        shape = tuple(int(n) for n in shape)
        cls = scipy.sparse.csc_matrix if m.format == "csc" else scipy.sparse.csr_matrix
        mat = cls((data, indices, indptr), shape=shape)
        mat.check_format(full_check=True)
        return mat.toarray().astype(np.float64)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(
            f"field '{name}' is not a valid sparse matrix ({type(exc).__name__}: {str(exc)[:100]})", path
        ) from None
