"""What the benchmarks that start child processes share: ending them, reading their results.

A child prints one line ``RESULT <json>``; whatever happens, every child ends with the run.
"""

import json
import signal
import subprocess
import time


def reap(procs, texts, grace=3.0):
    """End every child of ``procs`` ({key: Popen}) still running (SIGINT first, so that Fast
    DDS removes its shared-memory files; SIGKILL after ``grace`` seconds) and read the output
    of those not in ``texts`` yet; -> ``texts`` ({key: stdout text})."""
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    end = time.monotonic() + grace
    for key, p in procs.items():
        if key in texts and p.poll() is not None:
            continue
        try:
            out = p.communicate(timeout=max(0.1, end - time.monotonic()))[0]
        except subprocess.TimeoutExpired:
            p.kill()
            try:
                out = p.communicate(timeout=5)[0]
            except Exception:  # noqa: BLE001 - a child that cannot be read has no result
                out = ''
        except Exception:  # noqa: BLE001 - (its output was read already)
            out = ''
        texts.setdefault(key, out)
    return texts


def result_of(stdout):
    """The child's RESULT, or None."""
    for line in (stdout or '').splitlines():
        if line.startswith('RESULT '):
            return json.loads(line[7:])
    return None
