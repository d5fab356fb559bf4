"""A recorded bag's size at other writer settings: prints numbers, asserts nothing.

    ./eha run --controller proposed --trajectory vfs --case case1 --bag size30
    source tools/env.sh && python bench/bench_bag_size.py bags/size30

Reads the bag's messages (mcap reader, file order) and writes them again, in memory, with
eha_analysis.mcap_writer.McapWriter as the recorder does (one ``add_messages`` call per log
time, the bag's schemas and channels, 1 MiB chunks unless ``--chunk-size``), once per row:
zstd level, with or without message indexes (rosbag2's ``noMessageIndex``), the MCAP
sequence numbers (0 as rosbag2 writes them, or counting), and the what-if of a blank MAC
tag (``header.frame_id`` = sixteen '0', what a run without a run key publishes; the bags
keep the signed bytes). Each row: the .mcap size and the writer's CPU per message
(compression and CRC included; the smallest of ``--repeat`` writes).
"""

import argparse
import io
import itertools
import sys
import time
from pathlib import Path

from eha_analysis.mcap_writer import ZSTD_DEFAULT_LEVEL, ZSTD_FAST_LEVEL, McapWriter
from mcap.reader import make_reader

from eha_common import topics as T

#: (label, zstd level, message indexes, sequence 0, blank tags)
ROWS = [
    ('before: zstd_fast, counted sequences', ZSTD_FAST_LEVEL, True, False, False),
    ('zstd_fast, sequence 0', ZSTD_FAST_LEVEL, True, True, False),
    ('the bags: level 1, sequence 0', ZSTD_DEFAULT_LEVEL, True, True, False),
    ('level 3, sequence 0', 3, True, True, False),
    ('level 6, sequence 0', 6, True, True, False),
    ('level 1, no message indexes', ZSTD_DEFAULT_LEVEL, False, True, False),
    ('level 1, blank tags', ZSTD_DEFAULT_LEVEL, True, True, True),
    ('level 1, blank tags, no message indexes', ZSTD_DEFAULT_LEVEL, False, True, True),
]
_TAG_AT = 16                          # CDR header 4, stamp 8, frame_id length 4
_TAG_LEN = b'\x11\x00\x00\x00'     # frame_id: 16 characters and the NUL


def _blank(data):
    if data[12:16] == _TAG_LEN:
        return data[:_TAG_AT] + T.BLANK_TAG.encode() + data[_TAG_AT + T.TAG_LEN:]
    return data


def write(summary, batches, level, index, seq0, chunk_size):
    buf = io.BytesIO()
    w = McapWriter(buf, chunk_size=chunk_size, compression='zstd', level=level,
                   message_index=index)
    w.start('ros2', 'bench_bag_size')
    for s in summary.schemas.values():
        w.register_schema(s.name, s.encoding, s.data)
    for c in summary.channels.values():
        w.register_channel(c.topic, c.message_encoding, c.schema_id, c.metadata)
    t0 = time.process_time()
    n = 0
    for t, items in batches:
        w.add_messages(items, t, None if seq0 else n)
        n += len(items)
    w.finish()
    return len(buf.getvalue()), (time.process_time() - t0) / max(n, 1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('bag', help='bag directory or .mcap file')
    ap.add_argument('--chunk-size', type=int, default=1024 * 1024)
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args(argv)
    path = Path(args.bag)
    mcap = next(path.glob('*.mcap')) if path.is_dir() else path
    with open(mcap, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = [(ch.id, m.log_time, bytes(m.data))
                for _s, ch, m in reader.iter_messages(log_time_order=False)]
    print(f'{mcap}: {mcap.stat().st_size / 1e6:.2f} MB on disk, {len(msgs)} messages, '
          f'{sum(len(d) for *_, d in msgs) / 1e6:.2f} MB of payloads')
    print('| writer settings | .mcap [MB] | writer CPU per message [us] |\n|---|---:|---:|')
    for label, level, index, seq0, blank in ROWS:
        conv = _blank if blank else bytes
        batches = [(t, [(c, conv(d)) for c, _t, d in group])
                   for t, group in itertools.groupby(msgs, key=lambda m: m[1])]
        runs = [write(summary, batches, level, index, seq0, args.chunk_size)
                for _ in range(args.repeat)]
        size = runs[0][0]
        cpu = min(r[1] for r in runs)
        print(f'| {label} | {size / 1e6:.2f} | {cpu * 1e6:.2f} |', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
