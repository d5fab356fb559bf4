"""The in-process closed loop (eha_bringup.engine) compiled into one numba kernel: the fast
path for metrics (``eha sim``, ``eha sweep``, ``eha tune``), 4-6 times faster than
the Python loop (a 30 s run in about 0.3 s: python bench/bench_core.py).

The same run, not a second model: the kernel is generated from the block table and the
steps the blocks' cores declare (eha_bringup.kernel_source; each core's ``jit_step()``, a
law's ``jit_law()``: its ``@jitable`` function, plain Python in the nodes and the engine,
compiled here, with its named inputs, outputs, state and parameters), with the parameter
values the engine resolves (``engine.prepare``, the same cores) and the data flow of
docs/architecture.md section 2 (step k: plant sample, every downstream block from y_k and
the outputs of k-1, plant advance). A controller whose laws declare ``jit_law`` runs here
with no edit to this file (a plug-in's too: test/integration/test_plugin_controller.py). The
sensor noise is drawn up front from the plant's seeded generator, in the sensor stage's draw
order (its declared table: one generator, the same samples). Tests: every output equals
``engine.run_in_process`` bit for bit for every controller in every profile
(test/core/test_jit_engine.py).

The plant's stages come from their one chain definition (eha_plant.stages.CHAINS: the
realism and bench stages, computation delay, quantised output, valve input nonlinearity,
gain, spool; the sensors with offsets and gain errors; then every staged fault type,
scheduled through the plant rows ``faults.<type>.*``), each stage's declared step
(``jit_step()``, the function its ``__call__`` runs; an absent stage skipped), and the
integrator is the kernel's fixed part
(``kernel_source.PLANT_ADVANCE``, arguments from ``plant_args``; the bench forces inside it,
``plant._rk4x``). What the kernel does not cover runs on the Python engine (``run`` falls
back; ``unsupported`` says why): a controller whose law declares no ``jit_law``. The fault
monitor only reads and declares no step: the kernel records what it reads (y_k, sigma1_hat,
sigma2_hat, u) and ``run(..., monitor=True)`` runs it compiled over those arrays afterwards
(eha_observers.monitor.run_monitor, the same step functions as the node's core). Outputs: t,
z_d, z_true, u (the metrics, ``eha tune``'s bounds).
"""

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from eha_controller.trajectory import reference_table
from eha_observers.monitor import run_monitor
from eha_plant.jit import JitStep
from eha_plant.plant import NO_MECHANICS
from eha_plant.stages import CHAINS, jit_steps

from eha_bringup.engine import SimResult, prepare, run_in_process
from eha_bringup.kernel_source import PlantSteps, kernel, kernel_value
from eha_common import blocks

#: z_d and its derivatives at t_k = k Ts (eha_controller.trajectory.reference_table)
reference = reference_table


@dataclass
class Cores:
    """The cores of one run, built from the run's values as the engine builds them, and the
    steps the downstream ones declare (``jit_step()``; the blocks that declare none)."""

    plant: Any
    steps: dict[str, JitStep]
    missing: dict[str, str]          # block -> the class that declares no step


def _off_path(b: blocks.Block) -> bool:
    """Whether no block reads ``b``'s outputs (it may stay out of the kernel)."""
    return not any(blocks.readers_of(t) for t in b.outputs)


def _cores(values: dict[str, dict[str, Any]], ts: float, plant: bool = True) -> Cores:
    steps: dict[str, JitStep] = {}
    missing: dict[str, str] = {}
    for b in blocks.DOWNSTREAM:
        core = b.make_core(values[b.name], ts)
        declare = getattr(core, 'jit_step', None)
        step = declare() if declare is not None else None
        if step is not None:
            steps[b.name] = step
        elif not _off_path(b):
            missing[b.name] = type(getattr(core, 'law', core)).__name__
    return Cores(blocks.PLANT.make_core(values['plant'], ts) if plant else None, steps,
                 missing)


def _why(controller: str, cores: Cores) -> str | None:
    if not cores.missing:
        return None
    return (f'controller {controller!r}: ' + ', '.join(
        f'the {b} law {cls} declares no jitted step (jit_law)'
        for b, cls in cores.missing.items()))


def unsupported(controller: str, values: dict[str, dict[str, Any]]) -> str | None:
    """Why the kernel cannot run this (a sentence), or None: a block on the control path
    whose core declares no step (a law without ``jit_law``, e.g. a plug-in's)."""
    return _why(controller, _cores(values, values['plant']['control_period'], plant=False))


def plant_args(plant: Any) -> tuple[Any, ...]:
    """The plant's own part of the kernel's arguments (kernel_source.PLANT_ARGS: the
    integrator's), read off the plant's core the engine builds (the same nominal models)."""
    mech = plant.mechanics
    eha = plant.plant
    return (kernel_value(eha.params), tuple(float(x) for x in eha.disturbance.kernel_args()),
            tuple(float(x) for x in plant.fault.kernel_args()), eha.substeps,
            float(plant.u_max), tuple(float(x) for x in eha.state),
            mech is not None, mech if mech is not None else NO_MECHANICS)


def plant_steps(plant: Any) -> PlantSteps:
    """The declared steps of the plant core's stages, per chain of eha_plant.stages.CHAINS
    (ValueError for a stage not in them)."""
    return {kind: jit_steps(kind, getattr(plant, kind), plant.ts) for kind in CHAINS}


#: the kernel of the last run (tests: which one ran, its cache statistics)
last_kernel = None


def run(controller: str, scenario: Any, gains: Any = None, duration: float | None = None,
        params: Any = None, sections: tuple[dict[str, Any], ...] = (),
        fallback: bool = True, monitor: bool = False) -> SimResult:
    """SimResult (t, z_d, z_true, u; with ``monitor`` also the measured z, v, F, sigma1_hat,
    sigma2_hat and the fault monitor's outputs, eha_observers.monitor.run_monitor) of one
    run; FloatingPointError if it diverges. A run the kernel does not cover goes to
    engine.run_in_process (``fallback``, every output) or raises ValueError."""
    global last_kernel
    n, ts, values = prepare(controller, scenario, gains, duration, params, sections)
    cores = _cores(values, ts)
    why = _why(controller, cores)
    if why is not None:
        if not fallback:
            raise ValueError(why)
        return run_in_process(controller, scenario, gains, duration, params, sections)
    stages = plant_steps(cores.plant)
    k = last_kernel = kernel(cores.steps, stages)
    z_out = np.empty(n)
    rec: npt.NDArray[np.float64] = np.empty((n, len(k.recorded)))
    bad = k.function(n, float(ts), *plant_args(cores.plant), *k.args(cores.steps, n, stages),
                     z_out, rec)
    if bad >= 0:
        raise FloatingPointError(f'{controller}: the closed loop diverged at step {bad} '
                                 f'(t = {bad * ts:.3f} s)')
    t: Any = np.arange(n) * ts                 # float64 (numpy's stubs: floating[Any])
    col = {name: rec[:, j] for j, name in enumerate(k.recorded)}
    data: dict[str, Any] = {'t': t, 'z_d': reference(values['position_loop']['trajectory'], n,
                                                     float(ts))[:, 0].copy(),
                            'z_true': z_out, 'u': col['u'].copy()}
    if monitor:
        data.update(z=col['z'], v=col['v'], F=col['F'], sigma1_hat=col['sigma1_hat'],
                    sigma2_hat=col['sigma2_hat'])
        out = run_monitor(values['fault_monitor'], ts, t, data['z'], data['v'], data['F'],
                          data['sigma1_hat'], data['sigma2_hat'], data['u'])
        data.update(out)
    return SimResult(controller, scenario, data)
