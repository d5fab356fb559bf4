"""A recorded bag's size at other writer settings: prints numbers, asserts nothing.

    ./eha run --controller proposed --trajectory vfs --case case1 --bag size30
    source tools/env.sh && python bench/bench_bag_size.py bags/size30

Reads the bag's messages (mcap reader, file order) and writes them again, in memory, with
eha_analysis.mcap_writer.McapWriter as the recorder does (one ``add_messages`` call per log
time, the bag's schemas and channels, every MCAP sequence 0), once per row: zstd level
(rosbag2's ``compressionLevel`` names: Fastest -5, the ``zstd_fast`` preset's; Fast -3;
Default 1; Slow 5), with or without message indexes (rosbag2's ``noMessageIndex``), and the
samples' tags: blank (what the bags keep, eha_analysis.bag_writer) or signed, as the nodes
publish them (signed here with a random key: a MAC is 16 random hex characters whatever the
key). Chunks close at ``--chunk-size`` bytes of records (default 1 MiB) or, with
``--flush-steps N``, also every N log times' worth of sample steps (the recorder closes a
chunk at every ``flush_period`` flush: 0.25 s, i.e. 250 steps at real-time speed). Each row:
the .mcap size and the writer's CPU per message (compression and CRC included; the smallest
of ``--repeat`` writes).
"""

import argparse
import io
import secrets
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from eha_analysis.mcap_writer import ZSTD_DEFAULT_LEVEL, ZSTD_FAST_LEVEL, McapWriter
from mcap.reader import make_reader

from eha_common import topics as T

#: (label, zstd level, message indexes, signed tags)
ROWS = [
    ('signed tags, Default (1): the bags before', ZSTD_DEFAULT_LEVEL, True, True),
    ('signed tags, Fastest (-5)', ZSTD_FAST_LEVEL, True, True),
    ('**blank tags, Default (1): the bags**', ZSTD_DEFAULT_LEVEL, True, False),
    ('blank tags, Fastest (-5): zstd_fast as preset', ZSTD_FAST_LEVEL, True, False),
    ('blank tags, Fast (-3)', -3, True, False),
    ('blank tags, level 3', 3, True, False),
    ('blank tags, Slow (5)', 5, True, False),
    ('blank tags, Default (1), no message indexes', ZSTD_DEFAULT_LEVEL, False, False),
    ('signed tags, Default (1), no message indexes', ZSTD_DEFAULT_LEVEL, False, True),
]
#: (channel id, log time [ns], payload)
Message = tuple[int, int, bytes]
#: (log time [ns], [(channel id, payload)]) as the recorder hands them over
Batch = tuple[int, list[tuple[int, bytes]]]


def converters(summary: Any) -> tuple[Callable[[int, bytes], bytes],
                                         Callable[[int, bytes], bytes]]:
    """(blank, sign) of a (channel id, payload): the sample with the blank tag / signed with
    a random key; any other message as it is."""
    topics = {c.id: c.topic for c in summary.channels.values()}
    key = secrets.token_bytes(16)

    def blank(cid: int, data: bytes) -> bytes:
        topic = topics[cid]
        return T.codec(topic).unsigned(data) if topic in T.SAMPLED_TOPICS else data

    def sign(cid: int, data: bytes) -> bytes:
        topic = topics[cid]
        hit = T.fixed_layout(topic, data) if topic in T.SAMPLED_TOPICS else None
        return data if hit is None else T.encode_at(topic, hit[0], hit[1], key)
    return blank, sign


def write(summary: Any, batches: Sequence[Batch], level: int, index: bool,
          chunk_size: int, flush_steps: int) -> tuple[int, float]:
    """(.mcap bytes, writer CPU per message [s]) of the batches written at these settings."""
    buf = io.BytesIO()
    w = McapWriter(buf, chunk_size=chunk_size, compression='zstd', level=level,
                   message_index=index)
    w.start('ros2', 'bench_bag_size')
    for s in summary.schemas.values():
        w.register_schema(s.name, s.encoding, s.data)
    for c in summary.channels.values():
        w.register_channel(c.topic, c.message_encoding, c.schema_id, c.metadata)
    t0 = time.process_time()
    n = steps = 0
    for t, items in batches:
        w.add_messages(items, t, None)
        n += len(items)
        steps += len(items)
        if flush_steps and steps >= flush_steps * len(T.SAMPLED_TOPICS):
            w.flush()
            steps = 0
    w.finish()
    return len(buf.getvalue()), (time.process_time() - t0) / max(n, 1)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or '').split('\n')[0])
    ap.add_argument('bag', help='bag directory or .mcap file')
    ap.add_argument('--chunk-size', type=int, default=1024 * 1024)
    ap.add_argument('--flush-steps', type=int, default=0, metavar='N',
                    help='also close a chunk every N steps of samples (0: never)')
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args(argv)
    path = Path(args.bag)
    mcap = next(path.glob('*.mcap')) if path.is_dir() else path
    with open(mcap, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs: list[Message] = [(ch.id, m.log_time, bytes(m.data))
                               for _s, ch, m in reader.iter_messages(log_time_order=False)]
    print(f'{mcap}: {mcap.stat().st_size / 1e6:.2f} MB on disk, {len(msgs)} messages, '
          f'{sum(len(d) for *_, d in msgs) / 1e6:.2f} MB of payloads')
    blank, sign = converters(summary)
    print('| writer settings | .mcap [MB] | writer CPU per message [us] |\n|---|---:|---:|')
    for label, level, index, signed in ROWS:
        conv = sign if signed else blank
        batches: list[Batch] = []
        for c, t, d in msgs:
            if not batches or batches[-1][0] != t:
                batches.append((t, []))
            batches[-1][1].append((c, conv(c, d)))
        runs = [write(summary, batches, level, index, args.chunk_size, args.flush_steps)
                for _ in range(args.repeat)]
        size = runs[0][0]
        cpu = min(r[1] for r in runs)
        print(f'| {label} | {size / 1e6:.2f} | {cpu * 1e6:.2f} |', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
