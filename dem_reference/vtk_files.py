"""Small VTK XML writers and readers: ``.pvd`` collections and ``.vti`` image data.

Point clouds (``.vtu``) go through meshio; meshio has no ImageData, so the coarse-grained fields
are written here by hand in the VTK XML format ParaView reads: inline binary, base64, zlib
compressed in 32 KiB blocks, UInt64 headers (the layout vtkXMLWriter itself produces: the
block header and the compressed blocks are base64-encoded separately).
"""

from __future__ import annotations

import base64
import os
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import numpy as np


BLOCK_SIZE = 32768  # bytes of uncompressed data per zlib block, as VTK writes them
VTK_TYPES = {np.dtype("float32"): "Float32", np.dtype("float64"): "Float64",
             np.dtype("int32"): "Int32", np.dtype("int64"): "Int64"}
NUMPY_TYPES = {name: dtype for dtype, name in VTK_TYPES.items()}


def _encode_compressed(array: np.ndarray) -> str:
    """base64(header) + base64(zlib blocks); header = [blocks, block size, last size, sizes]."""
    raw = np.ascontiguousarray(array).astype(array.dtype.newbyteorder("<"), copy=False).tobytes()
    blocks = [raw[start:start + BLOCK_SIZE] for start in range(0, len(raw), BLOCK_SIZE)] or [b""]
    compressed = [zlib.compress(block) for block in blocks]
    last_size = len(raw) % BLOCK_SIZE  # 0 means the last block is full
    header = np.array([len(blocks), BLOCK_SIZE, last_size] + [len(c) for c in compressed],
                      dtype="<u8")
    return (base64.b64encode(header.tobytes()).decode("ascii")
            + base64.b64encode(b"".join(compressed)).decode("ascii"))


def _decode_compressed(text: str, dtype: np.dtype) -> np.ndarray:
    """Inverse of :func:`_encode_compressed` (UInt64 headers)."""
    text = "".join(text.split())
    first = base64.b64decode(text[:_base64_length(8 * 3)])
    block_count = int(np.frombuffer(first[:8], dtype="<u8")[0])
    header_length = _base64_length(8 * (3 + block_count))
    header = np.frombuffer(base64.b64decode(text[:header_length]), dtype="<u8")
    sizes = header[3:3 + block_count]
    payload = base64.b64decode(text[header_length:])
    pieces, offset = [], 0
    for size in sizes:
        pieces.append(zlib.decompress(payload[offset:offset + int(size)]))
        offset += int(size)
    return np.frombuffer(b"".join(pieces), dtype=dtype.newbyteorder("<")).astype(dtype)


def _base64_length(byte_count: int) -> int:
    return 4 * ((byte_count + 2) // 3)


def write_image_data(path: str | Path, origin: tuple[float, float, float],
                     spacing: tuple[float, float, float], shape: tuple[int, int, int],
                     point_data: dict[str, np.ndarray],
                     field_data: dict[str, float] | None = None) -> None:
    """Write a ``.vti`` file of point data on a regular grid (written atomically).

    shape = (nx, ny, nz) points; each scalar array has nx * ny * nz values and each vector
    array shape (nx * ny * nz, 3), both in VTK order (x fastest, then y, then z): a numpy
    array of shape (nz, ny, nx[, 3]) flattened in C order. ``field_data`` holds named
    scalars (e.g. the time) stored once per file.
    """
    path = Path(path)
    nx, ny, nz = shape
    extent = f"0 {nx - 1} 0 {ny - 1} 0 {nz - 1}"
    root = ET.Element("VTKFile", type="ImageData", version="1.0", byte_order="LittleEndian",
                      header_type="UInt64", compressor="vtkZLibDataCompressor")
    image = ET.SubElement(root, "ImageData", WholeExtent=extent,
                          Origin=" ".join(f"{v:.12g}" for v in origin),
                          Spacing=" ".join(f"{v:.12g}" for v in spacing))
    if field_data:
        fields = ET.SubElement(image, "FieldData")
        for name, value in field_data.items():
            array = np.array([value], dtype=np.float64)
            element = ET.SubElement(fields, "DataArray", type="Float64", Name=name,
                                    NumberOfTuples="1", format="binary")
            element.text = _encode_compressed(array)
    piece = ET.SubElement(image, "Piece", Extent=extent)
    points = ET.SubElement(piece, "PointData")
    for name, values in point_data.items():
        values = np.asarray(values)
        components = 1 if values.ndim == 1 else values.shape[1]
        if values.shape[0] != nx * ny * nz:
            raise ValueError(f"{name}: {values.shape[0]} values for {nx * ny * nz} points")
        element = ET.SubElement(points, "DataArray", type=VTK_TYPES[values.dtype], Name=name,
                                NumberOfComponents=str(components), format="binary")
        element.text = _encode_compressed(values.reshape(-1))
    ET.SubElement(piece, "CellData")
    temporary = path.with_name(path.name + ".tmp")
    ET.ElementTree(root).write(temporary, xml_declaration=True, encoding="utf-8")
    os.replace(temporary, path)


def read_image_data(path: str | Path) -> tuple[dict, dict[str, np.ndarray], dict[str, float]]:
    """Read a ``.vti`` written by :func:`write_image_data`.

    Returns (grid, point_data, field_data): grid has "origin", "spacing" (3-tuples, m) and
    "shape" (nx, ny, nz); point arrays come back flat in VTK order, vectors as (n, 3).
    """
    root = ET.parse(path).getroot()
    if root.get("compressor") != "vtkZLibDataCompressor" or root.get("header_type") != "UInt64":
        raise ValueError(f"{path}: only zlib-compressed UInt64-header .vti files are read")
    image = root.find("ImageData")
    low_x, high_x, low_y, high_y, low_z, high_z = (int(v) for v in
                                                   image.get("WholeExtent").split())
    grid = {"origin": tuple(float(v) for v in image.get("Origin").split()),
            "spacing": tuple(float(v) for v in image.get("Spacing").split()),
            "shape": (high_x - low_x + 1, high_y - low_y + 1, high_z - low_z + 1)}
    point_data = {}
    for element in image.find("Piece").find("PointData"):
        values = _decode_compressed(element.text or "", NUMPY_TYPES[element.get("type")])
        components = int(element.get("NumberOfComponents", "1"))
        point_data[element.get("Name")] = values.reshape(-1, components) if components > 1 \
            else values
    field_data = {}
    fields = image.find("FieldData")
    if fields is not None:
        for element in fields:
            field_data[element.get("Name")] = float(
                _decode_compressed(element.text or "", np.dtype("float64"))[0])
    return grid, point_data, field_data
