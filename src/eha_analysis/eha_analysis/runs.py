"""What names and keeps a recorded run: its labels (controller, trajectory, case, mode), the
plant's timing, and what a streamed score keeps of it for the figures (:class:`StreamedRun`,
the curves of :data:`CURVES`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from eha_analysis.series import FloatArray
from eha_common import registry
from eha_common import topics as node_io

if TYPE_CHECKING:
    from eha_analysis.bag import BagData

#: Order of the timing keys the plant publishes (others follow alphabetically).
TIMING_KEYS = ('mode', 'steps', 'speed_factor', 'period_jitter_p50_us', 'period_jitter_p99_us',
               'latency_p50_us', 'latency_p99_us', 'late_commands', 'missed_commands',
               'watchdog_trips', 'on_time_fraction')

#: the score of one run (eha_analysis.scoring.score_data, streamed.score_stream): JSON-able,
#: keys as built there ('bag', 'label', the run_info keys, 'tracking', 'faults', 'timing',
#: 'warnings', ...)
Score = dict[str, Any]



def choices() -> dict[str, tuple[str, ...]]:
    """{run key: known values in report order} (from eha_common.registry)."""
    return {'controller': registry.controller_names(), 'trajectory': registry.TRAJECTORIES,
            'case': registry.CASE_NAMES, 'mode': registry.MODES}



def run_info(data: BagData | StreamedRun) -> dict[str, str]:
    """controller / trajectory / case / mode of a run, per key from the first source that has
    it: metadata.yaml custom_data (the recorder writes it), params.yaml beside the bag, the
    bag's name (tokens that are registry names); '?' only if none has it."""
    sources: list[dict[str, Any]] = [getattr(data, 'custom_data', None) or {},
                                     data.params or {}]
    info = {}
    tokens = re.split(r'[_/]', data.label)
    for key, known in choices().items():
        value = next((src[key] for src in sources
                      if src.get(key) not in (None, '', '?')), None)
        if value is None:
            value = next((tok for tok in tokens if tok in known), None)
        info[key] = str(value) if value is not None else '?'
    return info



def plant_timing(diagnostics: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Key-values of the plant's last diagnostics status, in TIMING_KEYS order."""
    for name, values in diagnostics.items():
        if 'plant' in name:
            keys = [k for k in TIMING_KEYS if k in values]
            keys += sorted(k for k in values if k not in TIMING_KEYS)
            return {k: values[k] for k in keys}
    return {}



#: the curves the figures draw: name -> (topic, field, scale)
CURVES: dict[str, tuple[str, str, float]] = {
    'z_d': (node_io.REFERENCE, 'z_d', 1e3),
    'z': (node_io.STATE, 'z', 1e3),
    'sigma1': (node_io.TRUTH, 'sigma1', 1.0),
    'sigma2': (node_io.TRUTH, 'sigma2', 1.0),
    'sigma1_hat': (node_io.SIGMA1, 'sigma1_hat', 1.0),
    'sigma2_hat': (node_io.SIGMA2, 'sigma2_hat', 1.0),
    'wa_norm': (node_io.COMMAND, 'wa_norm', 1.0),
    'wc_norm': (node_io.COMMAND, 'wc_norm', 1.0),
}



@dataclass
class StreamedRun:
    """What a streamed score keeps of a bag for the figures and labels: envelopes
    (``curves``: name -> (t, y), see :data:`CURVES`, plus 'e' = z - z_d and 'e_true' =
    z_true - z_d in mm) and which of them are not all zero; memory independent of length."""
    path: Path
    curves: dict[str, tuple[FloatArray, FloatArray]]
    nonzero: dict[str, bool]
    topics: set[str]
    params: dict[str, Any]
    custom_data: dict[str, Any]
    finalized: bool
    warnings: list[str]
    missing: list[str]

    @property
    def label(self) -> str:
        return self.path.name.removesuffix('.mcap')


#: a scored run and what the figures draw of it (eha_analysis.report, eha_analysis.plots)
Run = tuple[Score, 'BagData | StreamedRun']
