"""Make the spatial input/output dims of an ONNX model symbolic, in memory, without the ``onnx`` package.

NanoTrack's backbone declares a fixed 1×3×255×255 input, but the tracker also runs it on the
127×127 template; onnxruntime refuses that ("Got invalid dimensions for input"). The graph itself
is fully convolutional, so we hand onnxruntime a copy whose declared graph inputs/outputs have H
and W replaced by named symbolic dims and whose intermediate shape annotations (``value_info``) are
dropped — the same edit ``../shared/reference/nanotrack/README.md`` describes for the golden. The
file on disk is never changed.

Only the protobuf wire format is needed for that: ModelProto.graph (field 7) → GraphProto.input
(11) / output (12) / value_info (13) → ValueInfoProto.name (1) / type (2) → TypeProto.tensor_type
(1) → Tensor.shape (2) → TensorShapeProto.dim (1) → Dimension.dim_value (1) | dim_param (2), field
numbers from onnx.proto. Every other byte (nodes, weights) is copied unchanged.
"""

from __future__ import annotations

from typing import Iterable, Iterator

LENGTH_DELIMITED, VARINT = 2, 0


def _read_varint(buf: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = buf[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        if byte < 0x80:
            return value, pos
        shift += 7


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _fields(buf: bytes) -> Iterator[tuple[int, int, bytes, bytes]]:
    """(field number, wire type, the field's raw bytes, its payload) for each field of a message."""
    pos = 0
    while pos < len(buf):
        start = pos
        key, pos = _read_varint(buf, pos)
        number, wire = key >> 3, key & 7
        if wire == VARINT:
            _, pos = _read_varint(buf, pos)
            payload = b""
        elif wire == LENGTH_DELIMITED:
            length, pos = _read_varint(buf, pos)
            payload, pos = buf[pos:pos + length], pos + length
        elif wire == 1:  # 64-bit
            payload, pos = b"", pos + 8
        elif wire == 5:  # 32-bit
            payload, pos = b"", pos + 4
        else:
            raise ValueError(f"unsupported protobuf wire type {wire}")
        yield number, wire, buf[start:pos], payload


def _message(number: int, payload: bytes) -> bytes:
    return _varint(number << 3 | LENGTH_DELIMITED) + _varint(len(payload)) + payload


def _replace(buf: bytes, number: int, edit) -> bytes:
    """Rewrite every length-delimited field ``number`` of ``buf`` with ``edit(payload)``."""
    return b"".join(_message(n, edit(p)) if n == number and w == LENGTH_DELIMITED else raw
                    for n, w, raw, p in _fields(buf))


def _symbolic_dims(value_info: bytes, from_axis: int) -> bytes:
    name = next((p.decode() for n, _, _, p in _fields(value_info) if n == 1), "tensor")

    def shape(payload: bytes) -> bytes:
        parts, axis = [], 0
        for n, w, raw, p in _fields(payload):
            if n == 1 and w == LENGTH_DELIMITED:
                if axis >= from_axis:
                    raw = _message(1, _message(2, f"{name}_dim{axis}".encode()))
                axis += 1
            parts.append(raw)
        return b"".join(parts)

    return _replace(value_info, 2, lambda t: _replace(t, 1, lambda tt: _replace(tt, 2, shape)))


def free_spatial_dims(model: bytes, names: Iterable[str], from_axis: int = 2) -> bytes:
    """Serialized ONNX model with axes ≥ ``from_axis`` of the graph inputs/outputs in ``names`` made symbolic."""
    wanted = {n.encode() for n in names}

    def graph(payload: bytes) -> bytes:
        parts = []
        for n, w, raw, p in _fields(payload):
            if n == 13:  # value_info: shapes inferred for 255×255; onnxruntime re-infers them
                continue
            if n in (11, 12) and any(f == 1 and v in wanted for f, _, _, v in _fields(p)):
                raw = _message(n, _symbolic_dims(p, from_axis))
            parts.append(raw)
        return b"".join(parts)

    return _replace(model, 7, graph)
