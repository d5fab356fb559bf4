"""Opening a rosbag2 (MCAP storage) bag of an EHA run: :func:`open_bag` locates the MCAP
file and its ``metadata.yaml``, checks that the file is ours (MCAP magic, header record,
``ros2`` profile, storage ``mcap``) and, for a recording that was not finalized (a killed
recorder: no footer), finds the end of its last whole record and gives the readers an
image of the file that ends there (:attr:`BagFile.image`: an empty DataEnd and a footer
without summary appended, MCAP spec records). Why a killed bag is so: eha_analysis.bag's
docstring. :class:`BagError` and :class:`BagWarning` are every bag module's errors. No ROS
imports, no reader: eha_analysis.bag reads what this opens."""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from eha_common import yaml_doc

MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_HEADER, _OP_FOOTER, _OP_CHUNK, _OP_DATA_END = 0x01, 0x02, 0x06, 0x0F


class BagError(Exception):
    """A bag that cannot be used or written (missing, empty, truncated, foreign, disk full);
    one line, names the file."""


class BagWarning(UserWarning):
    """A bag that is usable with limits (partial, not finalized)."""


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return f'{type(exc).__name__}: {text.splitlines()[0]}' if text else type(exc).__name__




# --------------------------------------------------------------------------- opening

@dataclass
class BagFile:
    """A located bag: its directory (or None), MCAP file, metadata and a readable image."""
    path: Path                      # what the user named
    mcap: Path
    directory: Path | None
    metadata: dict[str, Any] | None  # rosbag2_bagfile_information, or None
    finalized: bool                 # the MCAP file has its footer
    end: int | None = None          # not finalized: end of the last whole record [bytes]
    warnings: list[str] = field(default_factory=list)

    @property
    def image(self) -> bytes | None:
        """The recovered file (read up to ``end``, then a DataEnd and a footer) when not
        finalized, else None; built on demand (it is the whole file in memory)."""
        if self.end is None:
            return None
        with open(self.mcap, 'rb') as f:
            return _recovered_image(f.read(self.end), self.end)

    def stream(self) -> IO[bytes]:
        """The file to read: the recovered image in memory, or the file opened."""
        image = self.image
        return io.BytesIO(image) if image is not None else open(self.mcap, 'rb')  # noqa: SIM115

    def metadata_counts(self) -> dict[str, int] | None:
        if not self.metadata:
            return None
        return {t['topic_metadata']['name']: int(t['message_count'])
                for t in self.metadata.get('topics_with_message_count') or []}

    @property
    def custom_data(self) -> dict[str, str]:
        """metadata.yaml custom_data (what ran: controller, trajectory, case, ...), or {}."""
        data = (self.metadata or {}).get('custom_data')
        return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}

    @property
    def params(self) -> dict[str, Any]:
        """The scenario's params.yaml next to the bag (bringup writes it), or {}."""
        for cand in ([self.directory / 'params.yaml'] if self.directory else []) + \
                [self.mcap.parent / 'params.yaml']:
            if cand.is_file():
                try:
                    data = yaml_doc.read(cand)
                except yaml_doc.Error:
                    return {}
                return data if isinstance(data, dict) else {}
        return {}


def _scan_records(data: bytes | bytearray | memoryview | IO[bytes]) -> tuple[int, bool, int]:
    """(end of the last whole top-level record, saw footer, number of whole chunks) of the
    bytes ``data`` or of an open binary file (only the record headers are read)."""
    head: Callable[[int], bytes | bytearray | memoryview]
    if isinstance(data, (bytes, bytearray, memoryview)):
        buffer = data

        def head(pos: int) -> bytes | bytearray | memoryview:
            return buffer[pos:pos + 9]
        size = len(buffer)
    else:
        stream = data

        def head(pos: int) -> bytes | bytearray | memoryview:
            stream.seek(pos)
            return stream.read(9)
        stream.seek(0, os.SEEK_END)
        size = stream.tell()
    pos, chunks = len(MCAP_MAGIC), 0
    while pos + 9 <= size:
        rec = head(pos)
        op = rec[0]
        (length,) = struct.unpack_from('<Q', rec, 1)
        end = pos + 9 + length
        if end > size:
            break
        if op == _OP_FOOTER:
            return end, True, chunks
        if op == _OP_CHUNK:
            chunks += 1
        pos = end
    return pos, False, chunks


def _recovered_image(data: bytes, end: int) -> bytes:
    """The first ``end`` bytes plus an empty DataEnd, a summary-less footer and the magic."""
    tail = bytes([_OP_DATA_END]) + struct.pack('<QI', 4, 0)
    tail += bytes([_OP_FOOTER]) + struct.pack('<QQQI', 20, 0, 0, 0) + MCAP_MAGIC
    return data[:end] + tail


def open_bag(path: str | os.PathLike[str]) -> BagFile:
    """Locate and check a bag directory or .mcap file; raises BagError naming the file."""
    path = Path(path)
    directory, metadata = None, None
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_dir():
        directory = path
        meta = path / 'metadata.yaml'
        mcaps = sorted(path.glob('*.mcap'))
        if meta.is_file():
            try:
                doc = yaml_doc.read(meta)
                metadata = doc['rosbag2_bagfile_information']
                files = [path / Path(f).name for f in metadata['relative_file_paths']]
                storage = metadata.get('storage_identifier')
            except (yaml_doc.Error, KeyError, TypeError, UnicodeDecodeError) as exc:
                raise BagError(f'{meta}: not a rosbag2 metadata file ({exc})') from None
            if storage != 'mcap':
                raise BagError(f'{path}: foreign bag (storage {storage!r}, expected mcap)')
            if len(files) != 1:
                raise BagError(f'{path}: expected one MCAP file, metadata lists {len(files)}')
            if not files[0].is_file():
                raise BagError(f'{files[0]}: missing (listed in {meta})')
            mcap = files[0]
        elif mcaps:
            mcap = mcaps[0]
        elif any(path.iterdir()):
            raise BagError(f'{path}: foreign bag (no metadata.yaml and no .mcap file)')
        else:
            raise BagError(f'{path}: empty bag directory')
    else:
        mcap = path
    # the header and the last bytes only: a long bag is not read into memory to be opened
    try:
        with open(mcap, 'rb') as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(0)
            data = f.read(4096)
            f.seek(max(0, size - len(MCAP_MAGIC)))
            tail = f.read()
    except OSError as exc:
        raise BagError(f'{mcap}: unreadable ({exc.strerror or exc})') from None
    if not data:
        raise BagError(f'{mcap}: empty file')
    if not data.startswith(MCAP_MAGIC):
        raise BagError(f'{mcap}: not an MCAP file')
    if len(data) < 9 + len(MCAP_MAGIC) or data[len(MCAP_MAGIC)] != _OP_HEADER:
        raise BagError(f'{mcap}: truncated (no MCAP header record)')
    hstart = len(MCAP_MAGIC) + 9
    if hstart + 4 > len(data):
        raise BagError(f'{mcap}: truncated (no MCAP header record)')
    (plen,) = struct.unpack_from('<I', data, hstart)
    profile = data[hstart + 4:hstart + 4 + plen].decode(errors='replace')
    if profile != 'ros2':
        raise BagError(f'{mcap}: foreign MCAP file (profile {profile!r}, expected ros2)')
    bag = BagFile(path=path, mcap=mcap, directory=directory, metadata=metadata, finalized=True)
    if tail != MCAP_MAGIC or size < 2 * len(MCAP_MAGIC) + 29:
        try:
            with open(mcap, 'rb') as f:
                end, footer, chunks = _scan_records(f)
        except OSError as exc:
            raise BagError(f'{mcap}: unreadable ({exc.strerror or exc})') from None
        if footer:
            raise BagError(f'{mcap}: corrupt (data after the MCAP footer)')
        bag.finalized = False
        bag.end = end
        bag.warnings.append(
            f'{mcap}: recording was not finalized (no MCAP footer): read up to the last whole '
            f'chunk ({chunks} chunks, {size - end} trailing bytes dropped)')
    if directory is not None and metadata is None:
        bag.warnings.append(f'{directory}: no metadata.yaml, reading {mcap.name} alone')
    return bag


def as_bag(bag: BagFile | str | os.PathLike[str]) -> BagFile:
    """``bag`` itself if it is located already, else :func:`open_bag` of it."""
    return bag if isinstance(bag, BagFile) else open_bag(bag)

