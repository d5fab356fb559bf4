"""The machine's state, which every benchmark prints before and after its figures (timings
on this kind of machine vary by 2x between days: a figure is worth the state that gave it)."""

import os
import platform
from pathlib import Path


def state():
    """{'nproc', 'load' (1/5/15 min), 'cpu' (model name), 'kernel'}."""
    model = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return {'nproc': os.cpu_count(), 'load': os.getloadavg(),
            'cpu': model or platform.processor(), 'kernel': platform.release()}


def print_state(label='machine', extra=''):
    """Print one line of the machine's state, headed ``label``; -> the state."""
    m = state()
    load = m['load']
    print(f'{label}: nproc={m["nproc"]}, load average (1/5/15 min) {load[0]:.2f} '
          f'{load[1]:.2f} {load[2]:.2f}, CPU: {m["cpu"]}, kernel {m["kernel"]}'
          + (f', {extra}' if extra else ''), flush=True)
    return m


def print_load(label='load average at the end'):
    load = os.getloadavg()
    print(f'{label} {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}', flush=True)
