"""The one restricted unpickler for every pickle srpose's scripts are handed (issue 21).

Released checkpoints, detector weights and dataset indexes come from third-party hosts, and a
pickle can call any Python function while it loads. The converters read such files only here:

  load_torch(path, allow=TORCH)                torch.save files (zip archives and the legacy
                                               torch < 1.6 format) -> the saved object
  load_pickle(path, allow=NUMPY, encoding=...) a plain pickle -> the object
  load_numpy(path, allow=NUMPY, encoding=...)  what np.load(allow_pickle=True) reads: a pickle,
                                               an .npy or an .npz (-> dict of arrays)

A pickle global outside `allow` raises Refused, whose text is one line naming the file and the
global ("evil.ckpt: refused pickle global posix.system"); so does a call, NEWOBJ or BUILD that
the format does not need. Nothing named in a file is imported: every allowed global maps to an
object picked here, and the callables among them check their arguments (sizes are bounded by
the file's length, so a crafted size cannot allocate more memory than the file holds). The
pure-Python unpickler is used because CPython 3.11's C one allocates a memo array as large as
the biggest index a file names. Other damage (truncation, bad sizes) raises ordinary
exceptions (ValueError, pickle.UnpicklingError, ...).
"""
import _compat_pickle
import collections
import io
import math
import pickle
import struct
import warnings
import zipfile

# torch.jit._pickle.restore_type_tag wraps the dicts of files torch::pickle_save (srpose) writes.
TORCH = frozenset({
    "torch._utils._rebuild_tensor_v2", "collections.OrderedDict",
    "torch.jit._pickle.restore_type_tag", "torch.UntypedStorage",
    "torch.storage.UntypedStorage", "torch.DoubleStorage", "torch.FloatStorage",
    "torch.HalfStorage", "torch.BFloat16Storage", "torch.LongStorage", "torch.IntStorage",
    "torch.ShortStorage", "torch.CharStorage", "torch.ByteStorage", "torch.BoolStorage",
    "torch.ComplexDoubleStorage", "torch.ComplexFloatStorage",
})
# Lightning's AttributeDict (hyper_parameters of released checkpoints), read as a plain dict.
LIGHTNING = frozenset({
    "lightning.fabric.utilities.data.AttributeDict",
    "lightning_fabric.utilities.data.AttributeDict",
    "pytorch_lightning.utilities.parsing.AttributeDict",
})
# numpy arrays, dtypes and scalars (protocol 5 writes arrays as _frombuffer); numpy 2 writes
# numpy._core; Python 3 protocol-2 pickles write bytes as _codecs.encode(text, "latin1") and
# empty bytes as builtins.bytes() (named __builtin__.bytes, read with Python 2's names mapped
# as pickle does).
NUMPY = frozenset({
    "numpy.core.multiarray._reconstruct", "numpy._core.multiarray._reconstruct",
    "numpy.core.multiarray.scalar", "numpy._core.multiarray.scalar", "numpy.ndarray",
    "numpy.dtype", "numpy.core.numeric._frombuffer", "numpy._core.numeric._frombuffer",
    "_codecs.encode", "builtins.bytes",
})

_LEGACY_MAGIC = 0x1950a86a20f9469cfc6c
_LEGACY_PROTOCOL = 1001
# np.savez_compressed members inflate; a scene info is far below this.
_NPZ_LIMIT = 2 << 30


class Refused(Exception):
    """A pickle asked for something outside its format's allowlist."""


class _StorageKind:
    """What a torch storage global stands for: a dtype marker, never called."""

    def __init__(self, dtype):
        self.dtype = dtype


def _torch():
    import torch

    return torch


def _numpy():
    import numpy

    return numpy


# torch.<Name>Storage -> the torch dtype attribute it stands for.
_STORAGE_DTYPES = {
    "Double": "float64", "Float": "float32", "Half": "float16", "BFloat16": "bfloat16",
    "Long": "int64", "Int": "int32", "Short": "int16", "Char": "int8", "Byte": "uint8",
    "Bool": "bool", "ComplexDouble": "complex128", "ComplexFloat": "complex64", "Untyped": "uint8",
}


def _storage_kind(full_name):
    dtype = _STORAGE_DTYPES[full_name.rsplit(".", 1)[1][:-len("Storage")]]
    return lambda: _StorageKind(getattr(_torch(), dtype))


def _typed_storage(untyped, dtype):
    """A TypedStorage over `untyped`, as torch's own loader makes it (and, as it does, without
    torch 2's deprecation warning for user code)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "TypedStorage is deprecated")
        return _torch().storage.TypedStorage(wrap_storage=untyped, dtype=dtype)


def _storage_numel(storage):
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "TypedStorage is deprecated")
        return storage.size()


def _check_int_tuple(values, what):
    if not isinstance(values, tuple) or not all(type(v) is int and v >= 0 for v in values):
        raise ValueError(f"{what} must be a tuple of non-negative ints, got {values!r:.80}")


def _rebuild_tensor_v2(storage, offset, size, stride, requires_grad, hooks, metadata=None):
    """torch._utils._rebuild_tensor_v2 for our storages; refuses views past the storage."""
    torch = _torch()
    if not isinstance(storage, torch.storage.TypedStorage):
        raise ValueError(f"tensor storage is a {type(storage).__name__}, not a storage")
    _check_int_tuple(size, "tensor size")
    _check_int_tuple(stride, "tensor stride")
    if type(offset) is not int or offset < 0 or len(size) != len(stride):
        raise ValueError(f"bad tensor layout: offset {offset!r:.40}, size {size}, stride {stride}")
    numel = math.prod(size)
    end = offset + sum((n - 1) * s for n, s in zip(size, stride)) + 1 if numel else offset
    capacity = _storage_numel(storage)
    if numel > capacity or end > capacity:
        raise ValueError(f"tensor of size {size} does not fit its storage of {capacity}")
    if type(requires_grad) is not bool or not isinstance(hooks, dict) or hooks or metadata:
        raise ValueError("tensor with backward hooks or metadata")
    return torch._utils._rebuild_tensor_v2(storage, offset, size, stride, requires_grad,
                                           collections.OrderedDict())


def _restore_type_tag(value, type_str):
    """torch.jit._pickle.restore_type_tag: Python has no use for the tag."""
    if not isinstance(value, (dict, list)) or not isinstance(type_str, str):
        raise ValueError(f"restore_type_tag of a {type(value).__name__}")
    return value


def _np_reconstruct(subtype, shape, dtype_code):
    """numpy.core.multiarray._reconstruct: only the empty array that BUILD then fills."""
    np = _numpy()
    if subtype is not np.ndarray or shape != (0,):
        raise ValueError(f"_reconstruct of {subtype!r:.60} with shape {shape!r:.40}")
    return np.core.multiarray._reconstruct(np.ndarray, (0,), dtype_code)


def _np_frombuffer(buffer, dtype, shape, order):
    np = _numpy()
    if not isinstance(buffer, (bytes, bytearray)) or not isinstance(dtype, np.dtype) \
            or dtype.hasobject or order not in ("C", "F"):
        raise ValueError(f"numpy _frombuffer of {dtype!r:.40}")
    _check_int_tuple(shape, "array shape")
    return np.core.numeric._frombuffer(buffer, dtype, shape, order)


def _np_dtype(code, align=False, copy=True):
    np = _numpy()
    if not isinstance(code, str) or type(align) is not bool or type(copy) is not bool:
        raise ValueError(f"numpy.dtype{(code, align, copy)!r:.80}")
    return np.dtype(code, align, copy)


def _np_scalar(dtype, data):
    np = _numpy()
    if not isinstance(dtype, np.dtype) or dtype.hasobject or not isinstance(data, (bytes, str)):
        raise ValueError(f"numpy scalar of {dtype!r:.40}")
    return np.core.multiarray.scalar(dtype, data)


def _codecs_encode(text, encoding="utf-8"):
    if not isinstance(text, str) or encoding not in ("latin1", "latin-1"):
        raise ValueError(f"_codecs.encode to {encoding!r:.40}")
    return text.encode("latin1")


def _empty_bytes(*args):
    if args:  # bytes(n) would allocate n bytes
        raise ValueError("bytes() with arguments")
    return b""


def _attribute_dict():
    return dict


# name -> (what the pickle may do with it, resolver). "call": REDUCE target; "new": NEWOBJ
# target (cls.__new__(cls) without arguments); "mark": only passed as an argument.
_GLOBALS = {
    "torch._utils._rebuild_tensor_v2": ("call", lambda: _rebuild_tensor_v2),
    "collections.OrderedDict": ("call", lambda: collections.OrderedDict),
    "torch.jit._pickle.restore_type_tag": ("call", lambda: _restore_type_tag),
    "numpy.core.multiarray._reconstruct": ("call", lambda: _np_reconstruct),
    "numpy._core.multiarray._reconstruct": ("call", lambda: _np_reconstruct),
    "numpy.core.multiarray.scalar": ("call", lambda: _np_scalar),
    "numpy._core.multiarray.scalar": ("call", lambda: _np_scalar),
    "numpy.core.numeric._frombuffer": ("call", lambda: _np_frombuffer),
    "numpy._core.numeric._frombuffer": ("call", lambda: _np_frombuffer),
    "numpy.ndarray": ("mark", lambda: _numpy().ndarray),
    "numpy.dtype": ("call", lambda: _np_dtype),
    "_codecs.encode": ("call", lambda: _codecs_encode),
    "builtins.bytes": ("call", lambda: _empty_bytes),
}
_GLOBALS.update({name: ("mark", _storage_kind(name)) for name in TORCH
                 if name.endswith("Storage")})
_GLOBALS.update({name: ("new", _attribute_dict) for name in LIGHTNING})


class _Dispatch(dict):
    def __missing__(self, op):  # as the C unpickler says it
        raise pickle.UnpicklingError(f"invalid load key, {chr(op)!r}.")


class _Unpickler(pickle._Unpickler):
    """pickle's pure-Python unpickler, with every way to reach code routed through checks."""

    dispatch = _Dispatch(pickle._Unpickler.dispatch)

    def __init__(self, data, path, allow, encoding, persistent_load=None, file=None):
        super().__init__(file or io.BytesIO(data), encoding=encoding)
        self._path, self._allow, self._limit = path, allow, len(data)
        self._kinds = {}  # id(object from find_class) -> (kind, name, the object: kept alive)
        if persistent_load is not None:
            self.persistent_load = persistent_load

    def _refuse(self, what):
        raise Refused(f"{self._path}: refused pickle {what}")

    def find_class(self, module, name):
        if self.proto < 3 and self.fix_imports:  # Python 2 names, as pickle maps them
            module, name = _compat_pickle.NAME_MAPPING.get(
                (module, name), (_compat_pickle.IMPORT_MAPPING.get(module, module), name))
        full = f"{module}.{name}"
        if full not in self._allow or full not in _GLOBALS:
            self._refuse(f"global {full}"[:200])
        kind, resolve = _GLOBALS[full]
        obj = resolve()
        self._kinds[id(obj)] = (kind, full, obj)
        return obj

    def _kind(self, obj):
        return self._kinds.get(id(obj), (None, type(obj).__name__))[:2]

    def _call(self, func, args):
        kind, name = self._kind(func)
        if kind != "call":
            self._refuse(f"call of {name}")
        if not isinstance(args, tuple):
            raise pickle.UnpicklingError(f"arguments of {name} are not a tuple")
        return func(*args)

    def load_reduce(self):
        args = self.stack.pop()
        self.stack[-1] = self._call(self.stack[-1], args)

    def load_newobj(self):
        args = self.stack.pop()
        cls = self.stack.pop()
        kind, name = self._kind(cls)
        if kind != "new" or args:
            self._refuse(f"NEWOBJ of {name}")
        self.append(cls.__new__(cls))

    def load_newobj_ex(self):
        self.stack.pop()
        self.stack.pop()
        self._refuse(f"NEWOBJ_EX of {self._kind(self.stack.pop())[1]}")

    def load_inst(self):
        module = self.readline()[:-1].decode("ascii")
        name = self.readline()[:-1].decode("ascii")
        self.append(self._call(self.find_class(module, name), tuple(self.pop_mark())))

    def load_obj(self):
        args = self.pop_mark()
        cls = args.pop(0)
        self.append(self._call(cls, tuple(args)))

    def load_build(self):
        state = self.stack.pop()
        inst = self.stack[-1]
        np = _numpy() if type(inst).__module__ == "numpy" else None
        if type(inst) is collections.OrderedDict and isinstance(state, dict):
            inst.__dict__.update(state)  # a state dict's _metadata
        elif np is not None and type(inst) is np.ndarray:
            self._check_array_state(state)
            inst.__setstate__(state)
        elif np is not None and isinstance(inst, np.dtype):
            inst.__setstate__(state)
        else:
            self._refuse(f"BUILD of {type(inst).__name__}")

    def _check_array_state(self, state):
        # (version, shape, dtype, fortran, data); an element costs the file at least a byte.
        if not isinstance(state, tuple) or len(state) != 5:
            raise pickle.UnpicklingError("bad numpy array state")
        _check_int_tuple(state[1], "array shape")
        if math.prod(state[1]) > self._limit:
            raise ValueError(f"array of shape {state[1]} is larger than the file")

    def load_bytearray8(self):
        size, = struct.unpack("<Q", self.read(8))
        if size > self._limit:
            raise pickle.UnpicklingError(f"bytearray of {size} bytes is larger than the file")
        self.append(bytearray(self.read(size)))

    for _op, _method in ((pickle.REDUCE, load_reduce), (pickle.NEWOBJ, load_newobj),
                         (pickle.NEWOBJ_EX, load_newobj_ex), (pickle.INST, load_inst),
                         (pickle.OBJ, load_obj), (pickle.BUILD, load_build),
                         (pickle.BYTEARRAY8, load_bytearray8)):
        dispatch[_op[0]] = _method
    del _op, _method


def _read(path):
    with open(path, "rb") as f:
        return f.read()


def _storage_loader(read_record):
    """persistent_load of torch zip archives: ('storage', kind, key, location, numel)."""
    torch = _torch()
    storages = {}

    def persistent_load(pid):
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] in ("storage", b"storage")):
            raise pickle.UnpicklingError(f"unknown persistent id {pid!r:.60}")
        _, kind, key, _location, numel = pid
        if not isinstance(kind, _StorageKind) or not isinstance(key, str) or type(numel) is not int:
            raise pickle.UnpicklingError(f"bad storage id {pid!r:.60}")
        if key not in storages:
            nbytes = numel * torch._utils._element_size(kind.dtype)
            raw = read_record(f"data/{key}")
            if len(raw) != nbytes:
                raise ValueError(f"storage {key} has {len(raw)} bytes, the pickle says {nbytes}")
            untyped = torch.UntypedStorage.from_buffer(raw, dtype=torch.uint8) if raw \
                else torch.UntypedStorage(0)
            storages[key] = _typed_storage(untyped, kind.dtype)
        elif storages[key].dtype != kind.dtype:
            raise ValueError(f"storage {key} is read as two dtypes")
        return storages[key]

    return persistent_load


def _load_torch_zip(path, data, allow, encoding):
    archive = zipfile.ZipFile(io.BytesIO(data))
    members = {info.filename: info for info in archive.infolist()}
    pickles = [n for n in members if n.count("/") == 1 and n.endswith("/data.pkl")]
    if len(pickles) != 1:
        raise ValueError("not a torch.save archive (no single <archive>/data.pkl)")
    prefix = pickles[0][:-len("data.pkl")]
    if prefix + "constants.pkl" in members:
        raise ValueError("a TorchScript archive, not a torch.save file")

    def read_record(name):
        info = members.get(prefix + name)
        if info is None:
            raise ValueError(f"archive has no record {prefix + name}")
        if info.compress_type != zipfile.ZIP_STORED:
            raise ValueError(f"record {info.filename} is compressed (torch.save stores them)")
        return archive.read(info)

    if members.get(prefix + "byteorder") and read_record("byteorder") != b"little":
        raise ValueError("a big-endian torch archive")
    loader = _storage_loader(read_record)
    return _Unpickler(read_record("data.pkl"), path, allow, encoding, loader).load()


def _load_torch_legacy(path, data, allow, encoding):
    """torch < 1.6 (or _use_new_zipfile_serialization=False): magic, protocol, sys_info,
    the object, its storage keys, then per key an int64 element count and the raw bytes."""
    torch = _torch()
    if data[257:262] == b"ustar":
        raise ValueError("a tar-format torch file (torch < 0.4), not supported")
    stream = io.BytesIO(data)

    def header():
        return _Unpickler(data, path, frozenset(), encoding, file=stream).load()

    if header() != _LEGACY_MAGIC or header() != _LEGACY_PROTOCOL:
        raise ValueError("not a torch file (no torch magic number)")
    sys_info = header()
    if not isinstance(sys_info, dict) or sys_info.get("little_endian") is not True:
        raise ValueError("a big-endian legacy torch file")
    storages, budget = {}, [len(data)]

    def persistent_load(pid):
        if not (isinstance(pid, tuple) and len(pid) == 6 and pid[0] in ("storage", b"storage")):
            raise pickle.UnpicklingError(f"unknown persistent id {pid!r:.60}")
        _, kind, key, _location, numel, view = pid
        if not isinstance(kind, _StorageKind) or type(numel) is not int or numel < 0:
            raise pickle.UnpicklingError(f"bad storage id {pid!r:.60}")
        if view is not None:
            raise ValueError("storage views (torch < 1.0 files) are not supported")
        if key not in storages:
            nbytes = numel * torch._utils._element_size(kind.dtype)
            budget[0] -= nbytes
            if budget[0] < 0:
                raise ValueError("storages are larger than the file")
            storages[key] = _typed_storage(torch.UntypedStorage(nbytes), kind.dtype)
        return storages[key]

    result = _Unpickler(data, path, allow, encoding, persistent_load, file=stream).load()
    keys = header()
    if not isinstance(keys, list) or len(keys) != len(storages) or set(keys) != set(storages):
        raise ValueError("storage keys do not match the storages the object uses")
    for key in keys:
        storage = storages[key]
        count_bytes = stream.read(8)
        nbytes = storage.size() * storage.element_size()
        raw = stream.read(nbytes)
        if len(count_bytes) != 8 or struct.unpack("<q", count_bytes)[0] != storage.size() \
                or len(raw) != nbytes:
            raise ValueError(f"storage {key} is truncated or has the wrong size")
        if nbytes:
            target = torch.tensor([], dtype=torch.uint8).set_(storage.untyped())
            target.copy_(torch.frombuffer(bytearray(raw), dtype=torch.uint8))
    return result


def load_torch(path, allow=TORCH, encoding="utf-8"):
    """The object a torch.save file holds, tensors on the CPU (as torch.load(map_location="cpu")
    gives it), read with only the globals in `allow`."""
    data = _read(path)
    if data[:4] == b"PK\x03\x04":
        return _load_torch_zip(path, data, allow, encoding)
    return _load_torch_legacy(path, data, allow, encoding)


def load_pickle(path, allow=NUMPY, encoding="ASCII"):
    """The object a plain pickle holds; `encoding` as pickle.load's (latin1 for Python 2)."""
    data = _read(path)
    return _Unpickler(data, path, allow, encoding).load()


def _load_npy(path, data, allow, encoding):
    np = _numpy()
    stream = io.BytesIO(data)
    version = np.lib.format.read_magic(stream)
    if version not in ((1, 0), (2, 0)):
        raise ValueError(f"unsupported .npy version {version}")
    read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) \
        else np.lib.format.read_array_header_2_0
    shape, fortran, dtype = read_header(stream)  # literal_eval, no code
    if dtype.hasobject:
        array = _Unpickler(data, path, allow, encoding, file=stream).load()
        if not isinstance(array, np.ndarray):
            raise ValueError(f"an object .npy that holds a {type(array).__name__}")
        return array
    count = math.prod(shape)
    if len(data) - stream.tell() != count * dtype.itemsize:
        raise ValueError(f".npy data does not match its shape {shape}")
    array = np.frombuffer(data, dtype, count, stream.tell()).copy()
    return array.reshape(shape[::-1]).transpose() if fortran else array.reshape(shape)


def load_numpy(path, allow=NUMPY, encoding="ASCII"):
    """What np.load(path, allow_pickle=True) reads: a pickle (-> the object), an .npy (-> the
    array) or an .npz (-> dict of arrays), object arrays unpickled with only `allow`."""
    data = _read(path)
    if data[:6] == b"\x93NUMPY":
        return _load_npy(path, data, allow, encoding)
    if data[:4] != b"PK\x03\x04":
        return _Unpickler(data, path, allow, encoding).load()
    arrays = {}
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        if sum(info.file_size for info in archive.infolist()) > _NPZ_LIMIT:
            raise ValueError(f"members inflate to more than {_NPZ_LIMIT >> 30} GiB")
        for name in archive.namelist():
            member = archive.read(name)
            arrays[name[:-4] if name.endswith(".npy") else name] = \
                _load_npy(f"{path}:{name}", member, allow, encoding)
    return arrays
