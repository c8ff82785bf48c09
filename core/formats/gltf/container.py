"""The glTF container: document, buffers and accessors.

pygltflib parses the container (``.gltf`` JSON or the ``.glb`` chunks) into
its object model; buffers (GLB binary chunk, data URIs, external files next
to the asset) and accessors are decoded here with numpy, per the glTF 2.0
specification (§3.6 Binary data, §3.11 Animations' normalised rotations):

* a normalised signed integer ``c`` of ``b`` bits decodes to
  ``max(c / (2**(b-1) - 1), -1)``, an unsigned one to ``c / (2**b - 1)``;
* a sparse accessor is its base (the bufferView, or zeros) with ``count``
  elements replaced at the given indices.
"""
from __future__ import annotations

import base64
import os
import re
import urllib.parse

import numpy as np

from ...errors import KeybakeError
from ..streams import stream_folder

__all__ = ["Document", "load_document", "COMPONENTS", "WIDTH", "node_names"]

#: componentType -> little-endian numpy dtype.
COMPONENTS = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
#: accessor type -> number of components.
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
GLB_MAGIC = b"glTF"


def load_document(path: str, label: str):
    """Parse ``path`` (glTF JSON or GLB, told apart by the GLB magic) with pygltflib."""
    import pygltflib

    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise KeybakeError(f"cannot read: {e.strerror}", file=label) from None
    try:
        if data[:4] == GLB_MAGIC:
            gltf = pygltflib.GLTF2.load_from_bytes(data)
        else:
            gltf = pygltflib.GLTF2.from_json(data.decode("utf-8"))
    except Exception as e:  # pygltflib raises whatever its JSON/struct parsing raised
        reason = str(e).splitlines()[0][:120] if str(e) else type(e).__name__
        raise KeybakeError(f"expected a glTF 2.0 file (.gltf JSON or .glb), got one that does not parse: {reason}",
                           file=label) from None
    version = getattr(gltf.asset, "version", None) if gltf.asset else None
    if not str(version or "").startswith("2."):
        raise KeybakeError(f"expected glTF asset version 2.x, got {version!r}", file=label, pointer="/asset/version")
    return Document(gltf, path, label, glb=data[:4] == GLB_MAGIC)


class Document:
    """A parsed glTF asset with lazily decoded buffers.

    Parameters
    ----------
    gltf : pygltflib.GLTF2
    path : str
        The file on disk (external buffers are resolved next to it).
    label : str
        Name used in messages.
    glb : bool
        Whether the file is a GLB container (buffer 0 may be its BIN chunk).
    """

    def __init__(self, gltf, path: str, label: str, glb: bool):
        self.gltf = gltf
        self.path = path
        self.label = label
        self.glb = glb
        self._buffers: dict[int, bytes] = {}

    def error(self, what: str, pointer: str) -> KeybakeError:
        return KeybakeError(what, file=self.label, pointer=pointer)

    def buffer(self, index: int) -> bytes:
        """The bytes of buffer ``index`` (GLB chunk, data URI or external file)."""
        if index in self._buffers:
            return self._buffers[index]
        buffers = self.gltf.buffers or []
        if not 0 <= index < len(buffers):
            raise self.error(f"expected a buffer index below {len(buffers)}, got {index}", "/buffers")
        buf = buffers[index]
        where = f"/buffers/{index}"
        if buf.uri is None:
            if not (self.glb and index == 0):
                raise self.error("expected a uri (only buffer 0 of a .glb may omit it)", where)
            data = self.gltf.binary_blob() or b""
        elif buf.uri.startswith("data:"):
            head, sep, body = buf.uri.partition(",")
            if not head.endswith(";base64"):
                raise self.error("expected a base64 data URI", f"{where}/uri")
            data = base64.b64decode(body)
        else:
            folder = stream_folder() or os.path.dirname(os.path.abspath(self.path))  # stdin: the current folder
            file = os.path.join(folder, urllib.parse.unquote(buf.uri))
            try:
                with open(file, "rb") as f:
                    data = f.read()
            except OSError as e:
                raise self.error(f"cannot read external buffer {buf.uri!r}: {e.strerror}", f"{where}/uri") from None
        if len(data) < (buf.byteLength or 0):
            raise self.error(f"expected {buf.byteLength} bytes, got {len(data)}", where)
        self._buffers[index] = data
        return data

    def _view_array(self, view_index: int, byte_offset: int, dtype: np.dtype, count: int, width: int,
                    pointer: str, strided: bool = True) -> np.ndarray:
        views = self.gltf.bufferViews or []
        if not 0 <= view_index < len(views):
            raise self.error(f"expected a bufferView index below {len(views)}, got {view_index}", pointer)
        view = views[view_index]
        compressed = [e for e in (view.extensions or {}) if "meshopt" in e.lower()]
        if compressed:
            raise self.error(f"bufferView {view_index} is {compressed[0]}-compressed, which keybake does not decode "
                             "(decompress the file first)", pointer)
        data = self.buffer(view.buffer)
        element = dtype.itemsize * width
        stride = (view.byteStride or element) if strided else element
        start = (view.byteOffset or 0) + (byte_offset or 0)
        need = (byte_offset or 0) + (stride * (count - 1) + element if count else 0)
        if need > view.byteLength or (view.byteOffset or 0) + view.byteLength > len(data):
            raise self.error(f"expected {need} bytes inside bufferView {view_index}, got {view.byteLength}", pointer)
        if count == 0:
            return np.zeros((0, width), dtype)
        return np.ndarray((count, width), dtype, buffer=data, offset=start, strides=(stride, dtype.itemsize))

    def accessor(self, index: int) -> np.ndarray:
        """Accessor ``index`` decoded to float64, shape (count, components).

        Normalised integers are decoded by the specification's formulas.
        """
        accessors = self.gltf.accessors or []
        pointer = f"/accessors/{index}"
        if not isinstance(index, int) or not 0 <= index < len(accessors):
            raise self.error(f"expected an accessor index below {len(accessors)}, got {index}", pointer)
        acc = accessors[index]
        if acc.componentType not in COMPONENTS or acc.type not in WIDTH:
            raise self.error(f"expected a known componentType and type, got {acc.componentType} {acc.type}", pointer)
        dtype = np.dtype(COMPONENTS[acc.componentType])
        width = WIDTH[acc.type]
        if acc.type.startswith("MAT") and dtype.itemsize < 4 and acc.type != "MAT4":
            raise self.error(f"{acc.type} of {dtype.itemsize}-byte components (padded columns) is not supported", pointer)
        if acc.bufferView is None:
            raw = np.zeros((acc.count, width), dtype)
        else:
            raw = self._view_array(acc.bufferView, acc.byteOffset, dtype, acc.count, width, pointer)
        values = raw.astype(np.float64)
        if acc.sparse is not None:
            self._apply_sparse(values, acc, dtype, width, pointer)
        if acc.normalized and dtype.kind in "iu":
            values = decode_normalized(values, dtype)
        return values

    def _apply_sparse(self, values, acc, dtype, width, pointer) -> None:
        sparse = acc.sparse
        if sparse.count == 0:
            return
        idx_type = COMPONENTS.get(sparse.indices.componentType)
        if idx_type is None or idx_type == "<f4" or idx_type.startswith("<i"):
            raise self.error(f"expected unsigned sparse indices, got componentType {sparse.indices.componentType}",
                             f"{pointer}/sparse/indices")
        idx = self._view_array(sparse.indices.bufferView, sparse.indices.byteOffset, np.dtype(idx_type), sparse.count,
                               1, f"{pointer}/sparse/indices", strided=False)[:, 0].astype(np.int64)
        if idx.size and (idx.max() >= acc.count or np.any(np.diff(idx) <= 0)):
            raise self.error(f"expected strictly increasing sparse indices below {acc.count}", f"{pointer}/sparse/indices")
        vals = self._view_array(sparse.values.bufferView, sparse.values.byteOffset, dtype, sparse.count, width,
                                f"{pointer}/sparse/values", strided=False)
        values[idx] = vals


def decode_normalized(values: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """glTF 2.0 normalised integer decoding (signed: ``max(c / (2^(b-1)-1), -1)``)."""
    bits = dtype.itemsize * 8
    if dtype.kind == "i":
        return np.maximum(values / (2.0 ** (bits - 1) - 1), -1.0)
    return values / (2.0 ** bits - 1)


_INVALID = re.compile(r"[^A-Za-z0-9_]")


def _identifier(name: str | None, index: int) -> str:
    """A USD prim name from a node name: invalid characters become ``_``; unnamed nodes ``node<index>``."""
    text = _INVALID.sub("_", name or "")
    if not text:
        return f"node{index}"
    return "_" + text if text[0].isdigit() else text


def node_names(gltf, label: str = "") -> tuple[list, list]:
    """Prim paths of every node and each node's parent index.

    Returns
    -------
    paths : list of str
        ``/Root/Child`` per node index: sanitised names, made unique among
        siblings by a ``_1``, ``_2`` … suffix (in node index order).
    parents : list of int or None
    """
    nodes = gltf.nodes or []
    parents: list = [None] * len(nodes)
    for i, node in enumerate(nodes):
        for c in node.children or []:
            if not 0 <= c < len(nodes) or parents[c] is not None or c == i:
                raise KeybakeError(f"expected each node to have at most one parent, got node {c} twice or out of range",
                                   file=label, pointer=f"/nodes/{i}/children")
            parents[c] = i
    paths: list = [None] * len(nodes)
    taken: dict = {}

    def path_of(i: int, depth: int = 0) -> str:
        if paths[i] is None:
            if depth > len(nodes):
                raise KeybakeError("expected a node tree, got a cycle of children", file=label, pointer=f"/nodes/{i}")
            head = "" if parents[i] is None else path_of(parents[i], depth + 1)
            base = _identifier(nodes[i].name, i)
            name, n = base, 0
            siblings = taken.setdefault(head, set())
            while name in siblings:
                n += 1
                name = f"{base}_{n}"
            siblings.add(name)
            paths[i] = f"{head}/{name}"
        return paths[i]

    for i in range(len(nodes)):
        path_of(i)
    return paths, parents


def raw_json(path: str, label: str) -> dict:
    """The asset's JSON exactly as stored (no defaults added), from a .gltf or a .glb's JSON chunk."""
    import json
    import struct

    with open(path, "rb") as f:
        data = f.read()
    if data[:4] == GLB_MAGIC:
        length, kind = struct.unpack_from("<I4s", data, 12)
        if kind != b"JSON":
            raise KeybakeError(f"expected the GLB's first chunk to be JSON, got {kind!r}", file=label)
        data = data[20:20 + length]
    return json.loads(data.decode("utf-8"))
