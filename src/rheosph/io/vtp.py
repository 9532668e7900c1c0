"""VTK XML PolyData (``.vtp``) and ParaView collection (``.pvd``) files, written by hand.

Format: VTK's XML file formats ("VTK File Formats", Kitware, section "XML File
Formats"), ``VTKFile`` version 1.0, ``byte_order="LittleEndian"``,
``header_type="UInt64"``.

Every ``DataArray`` is ``format="binary"``: inline, base64, uncompressed. Its text
is one base64 run over ``header + data``, as vtkXMLWriter writes uncompressed
binary arrays (checked against VTK 9.7's reader and writer). The header is one
little-endian UInt64 (``header_type="UInt64"``): the number of bytes of *data*
that follow, not counting the header itself. The file stays well-formed XML (raw
appended data would not), so any XML parser can read it.

Particles are vertex cells: ``<Verts>`` holds ``connectivity = [0, 1, ..., N-1]``
and ``offsets = [1, 2, ..., N]`` (the end of each cell in ``connectivity``), both
Int64. Without them ParaView reads the points but shows nothing in the Surface
representation.

Points are stored as Float64, floating point fields as Float32 (enough for
plotting, half the size), integer fields as Int32/Int64 and booleans as UInt8.

Files are written atomically (:mod:`rheosph.io.atomic`: a temporary file in the same
folder, fsync, then ``os.replace``), so a reader (or a crash) never sees half a file.
"""

from __future__ import annotations

import base64
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Iterable, Mapping
from xml.sax.saxutils import quoteattr

import numpy as np

from rheosph.io.atomic import atomic_write_bytes

__all__ = [
    "write_polydata",
    "read_polydata",
    "write_pvd",
    "read_pvd",
    "atomic_write_bytes",
]

#: numpy (kind, itemsize) -> VTK type name
_VTK_TYPE = {
    ("f", 4): "Float32",
    ("f", 8): "Float64",
    ("i", 4): "Int32",
    ("i", 8): "Int64",
    ("u", 1): "UInt8",
    ("u", 4): "UInt32",
    ("u", 8): "UInt64",
}
#: VTK type name -> numpy dtype, for the reader
_NP_TYPE = {
    "Float32": np.dtype("<f4"),
    "Float64": np.dtype("<f8"),
    "Int8": np.dtype("i1"),
    "UInt8": np.dtype("u1"),
    "Int16": np.dtype("<i2"),
    "UInt16": np.dtype("<u2"),
    "Int32": np.dtype("<i4"),
    "UInt32": np.dtype("<u4"),
    "Int64": np.dtype("<i8"),
    "UInt64": np.dtype("<u8"),
}
_HEADER = np.dtype("<u8")  # header_type="UInt64"


# ----------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------


def _field_array(name: str, values, n: int) -> np.ndarray:
    """Return ``values`` as a C-contiguous little-endian array of the stored dtype, shape (n, k)."""
    a = np.asarray(values)
    if a.ndim == 1:
        a = a.reshape(-1, 1)
    if a.ndim != 2 or a.shape[0] != n:
        raise ValueError(
            f"point field {name!r} has shape {np.shape(values)}; expected ({n},) or ({n}, k)"
        )
    if a.dtype == np.bool_:
        a = a.astype("u1")
    elif np.issubdtype(a.dtype, np.floating):
        with np.errstate(over="ignore"):  # beyond float32's 3.4e38: inf in the frame, no warning
            a = a.astype("<f4")
    elif np.issubdtype(a.dtype, np.signedinteger):
        a = a.astype("<i4" if a.dtype.itemsize <= 4 else "<i8")
    elif np.issubdtype(a.dtype, np.unsignedinteger):
        a = a.astype("u1" if a.dtype.itemsize == 1 else ("<u4" if a.dtype.itemsize <= 4 else "<u8"))
    else:
        raise TypeError(f"point field {name!r} has unsupported dtype {a.dtype}")
    return np.ascontiguousarray(a)


def _encode(a: np.ndarray) -> str:
    """Inline binary payload: base64(UInt64 byte count of the data + raw little-endian data)."""
    raw = np.ascontiguousarray(a).tobytes()
    header = np.array([len(raw)], dtype=_HEADER).tobytes()
    return base64.b64encode(header + raw).decode("ascii")


def _data_array(a: np.ndarray, name: str, indent: str) -> str:
    """One ``<DataArray>`` element holding ``a`` (shape (n,) or (n, k))."""
    ncomp = 1 if a.ndim == 1 else a.shape[1]
    vtk_type = _VTK_TYPE[(a.dtype.kind, a.dtype.itemsize)]
    return (
        f"{indent}<DataArray type=\"{vtk_type}\" Name={quoteattr(name)} "
        f"NumberOfComponents=\"{ncomp}\" format=\"binary\">{_encode(a)}</DataArray>\n"
    )


# ----------------------------------------------------------------------------
# PolyData
# ----------------------------------------------------------------------------


def write_polydata(
    path: str | os.PathLike,
    points,
    point_data: Mapping[str, object] | None = None,
    *,
    time: float | None = None,
) -> Path:
    """Write particles as a VTK XML PolyData file (``.vtp``) with one vertex cell per point.

    Parameters
    ----------
    path : path-like
        Output file; its folder must exist. Written atomically.
    points : array_like, shape (N, 3)
        Positions [m]; stored as Float64.
    point_data : mapping of str to array_like, optional
        Per-point fields, each of shape (N,) (scalar) or (N, k) (k components,
        e.g. velocity [m/s] with k = 3). Floating point fields are stored as Float32.
    time : float, optional
        Simulated time [s]; stored as the ``TimeValue`` field-data array, which
        ParaView shows when the file is opened on its own.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    x = np.ascontiguousarray(np.asarray(points, dtype="<f8"))
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {x.shape}")
    n = x.shape[0]
    fields = {name: _field_array(name, values, n) for name, values in (point_data or {}).items()}

    # ParaView picks the active scalar / vector from these attributes
    active = []
    scalars = next((k for k, a in fields.items() if a.shape[1] == 1), None)
    vectors = next((k for k, a in fields.items() if a.shape[1] == 3), None)
    if scalars is not None:
        active.append(f" Scalars={quoteattr(scalars)}")
    if vectors is not None:
        active.append(f" Vectors={quoteattr(vectors)}")

    parts = [
        '<?xml version="1.0"?>\n',
        '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">\n',
        "  <PolyData>\n",
    ]
    if time is not None:
        parts += [
            "    <FieldData>\n",
            '      <DataArray type="Float64" Name="TimeValue" NumberOfTuples="1" '
            f'format="binary">{_encode(np.array([time], dtype="<f8"))}</DataArray>\n',
            "    </FieldData>\n",
        ]
    parts.append(
        f'    <Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" '
        'NumberOfStrips="0" NumberOfPolys="0">\n'
    )
    parts.append(f"      <PointData{''.join(active)}>\n")
    for name, a in fields.items():
        parts.append(_data_array(a if a.shape[1] > 1 else a[:, 0], name, "        "))
    parts.append("      </PointData>\n")
    parts.append("      <Points>\n")
    parts.append(_data_array(x, "Points", "        "))
    parts.append("      </Points>\n")
    parts.append("      <Verts>\n")
    parts.append(_data_array(np.arange(n, dtype="<i8"), "connectivity", "        "))
    parts.append(_data_array(np.arange(1, n + 1, dtype="<i8"), "offsets", "        "))
    parts.append("      </Verts>\n")
    parts += ["    </Piece>\n", "  </PolyData>\n", "</VTKFile>\n"]
    atomic_write_bytes(path, "".join(parts).encode("utf-8"))
    return path


def _decode(elem: ET.Element, header_dtype: np.dtype) -> np.ndarray:
    """Decode one inline, uncompressed binary ``<DataArray>``.

    Accepts one base64 run over header and data (what :func:`write_polydata` and
    VTK write) and also two runs, header and data each padded on its own (other writers).
    """
    dtype = _NP_TYPE[elem.get("type")]
    text = "".join((elem.text or "").split())
    hsize = header_dtype.itemsize
    hchars = 4 * ((hsize + 2) // 3)  # length of the separately padded header run
    head = base64.b64decode(text[:hchars])
    nbytes = int(np.frombuffer(head[:hsize], dtype=header_dtype)[0])
    if "=" in text[:hchars]:  # two runs: the header was padded on its own
        raw = base64.b64decode(text[hchars:])
    else:  # one run over header and data
        raw = base64.b64decode(text)[hsize:]
    if len(raw) != nbytes:
        raise ValueError(
            f"DataArray {elem.get('Name')!r}: header says {nbytes} bytes, found {len(raw)}"
        )
    a = np.frombuffer(raw, dtype=dtype).copy()
    ncomp = int(elem.get("NumberOfComponents", "1"))
    return a.reshape(-1, ncomp) if ncomp > 1 else a


def read_polydata(path: str | os.PathLike, *, with_verts: bool = False):
    """Read a ``.vtp`` file written by :func:`write_polydata` (inline binary only).

    Parameters
    ----------
    path : path-like
        File to read.
    with_verts : bool
        Also return the vertex cells as ``(connectivity, offsets)``.

    Returns
    -------
    points : ndarray, shape (N, 3)
    point_data : dict of str to ndarray
        Each (N,) or (N, k), in the stored dtype (Float32 for floating fields).
    verts : tuple of ndarray, only if ``with_verts``
    """
    root = ET.parse(path).getroot()
    if root.get("type") != "PolyData":
        raise ValueError(f"{path}: not a PolyData file (type={root.get('type')!r})")
    if root.get("byte_order", "LittleEndian") != "LittleEndian":
        raise ValueError(f"{path}: only LittleEndian files are supported")
    header_dtype = np.dtype("<u8") if root.get("header_type") == "UInt64" else np.dtype("<u4")
    piece = root.find("PolyData/Piece")
    for elem in piece.iter("DataArray"):
        if elem.get("format") != "binary":
            raise ValueError(f"{path}: only format='binary' DataArrays are supported")
    points = _decode(piece.find("Points/DataArray"), header_dtype).reshape(-1, 3)
    point_data = {
        elem.get("Name"): _decode(elem, header_dtype) for elem in piece.findall("PointData/DataArray")
    }
    if not with_verts:
        return points, point_data
    verts = {e.get("Name"): _decode(e, header_dtype) for e in piece.findall("Verts/DataArray")}
    return points, point_data, (verts.get("connectivity"), verts.get("offsets"))


# ----------------------------------------------------------------------------
# PVD collection
# ----------------------------------------------------------------------------


def write_pvd(path: str | os.PathLike, entries: Iterable[tuple[float, str]]) -> Path:
    """Write a ParaView collection (``.pvd``) listing one dataset per time step.

    Parameters
    ----------
    path : path-like
        Output file, written atomically, so it is valid after every call.
    entries : iterable of (float, str)
        ``(time [s], file)`` pairs, ``file`` relative to the folder of ``path``
        (forward slashes), in the order they should appear.
    """
    lines = [
        '<?xml version="1.0"?>\n',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n',
        "  <Collection>\n",
    ]
    for t, file in entries:
        lines.append(
            f'    <DataSet timestep="{float(t)!r}" group="" part="0" file={quoteattr(str(file))}/>\n'
        )
    lines += ["  </Collection>\n", "</VTKFile>\n"]
    path = Path(path)
    atomic_write_bytes(path, "".join(lines).encode("utf-8"))
    return path


def read_pvd(path: str | os.PathLike) -> list[tuple[float, str]]:
    """Return the ``(timestep, file)`` pairs of a ``.pvd`` collection, in file order."""
    root = ET.parse(path).getroot()
    if root.get("type") != "Collection":
        raise ValueError(f"{path}: not a Collection file (type={root.get('type')!r})")
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]
