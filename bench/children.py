"""What the benchmarks that start child processes share: ending them, reading their results.

A child prints one line ``RESULT <json>``; whatever happens, every child is killed at the end.
"""

import json


def reap(procs, texts):
    """Kill every child of ``procs`` ({key: Popen}) still running and read the output of those
    not in ``texts`` yet; -> ``texts`` ({key: stdout text})."""
    for key, p in procs.items():
        if p.poll() is None:
            p.kill()
        if key not in texts:
            try:
                texts[key] = p.communicate(timeout=5)[0]
            except Exception:  # noqa: BLE001 - a child that cannot be read has no result
                texts[key] = ''
    return texts


def result_of(stdout):
    """The child's RESULT, or None."""
    for line in (stdout or '').splitlines():
        if line.startswith('RESULT '):
            return json.loads(line[7:])
    return None
