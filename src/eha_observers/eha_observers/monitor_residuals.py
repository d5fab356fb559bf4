"""The fault monitor's residuals (docs/faults.md section 3), one step at a time: the flow
residual against its healthy baseline and the flow hypotheses (three, and the saturated
valve's commanded-flow LOE), the kinematic residual, the force-balance residual against its
baseline. ``@jitable``: the node, the Python engine and the jitted engine run this one
implementation (eha_observers.monitor).

- **flow** (the matched DO): sigma2 = (4 A beta_e / Vc) (q_Le - Cf sqrt|P_L| sign P_L)
  (eq. 5-7, ``eha_plant.dynamics.sigma2``), and a valve fault adds the flow the nominal
  eq. 2 does not see. q = sigma2_hat Vc / (4 A beta_e) [m^3/s] against three regressors
  (P_L and v low-passed, time constant ``monitor.flow_tau``, as the DO's estimate lags):
  phi = -sqrt|P_L| sign P_L (leakage: q = Cf phi), m = -A v (valve LOE: in closed loop the
  controller restores the flow, so the deficit of a valve that delivers rho times the
  commanded flow is (1 - rho) Q_nom(u) = ((1 - rho) / rho) A v), psi = ks sqrt(Ps - sign(u)
  P_L) (valve bias: q = b psi). *Healthy baseline*: an exponentially weighted least-squares
  fit of q on (phi, m, psi), window ``monitor.baseline_window``, frozen while a flow check
  is pending or an alarm is latched. *Innovation* e = q - baseline. *Three competing
  single-fault hypotheses* (generalised likelihood ratio): each regressor's own
  one-parameter EW least-squares fit of e (window ``monitor.window``), theta_i = S_fe / S_ff,
  gives cf_hat = theta_phi, rho_hat = 1 / (1 + theta_m), bias_hat = theta_psi; the
  explained sum of squares S_fe^2 / S_ff names the flow fault (eha_observers.monitor_alarm).
  *The saturated valve* (issue 20): a valve that delivers rho times the commanded flow
  Q_nom(u) = ks u sqrt(max(Ps - sign(u) P_L, 0)) (eq. 2, u_k-2 and P_L,k-1 as psi's, low-passed
  like v) leaves the deficit q = (1 - rho) (-Q_nom) also when it saturates and the piston
  hardly moves (a dead valve, 1 - rho = 0.99: m = -A v has nothing to fit, and a leak or a
  bias was named). A fourth one-parameter fit of e on -Q_nom (same window) gives 1 - rho and
  its explained sum of squares; it does not replace m: Q_nom(u) carries the controller's
  compensation of *any* flow fault (in closed loop Q_nom ~ A v - q), so it explains a leak's
  or a bias' innovation too (realistic held-out runs: up to 1.23 x the true hypothesis'
  sum of squares), and alarm_step names valve LOE by it only where valve bias won and it
  explains ``monitor.cmd_ratio`` times the bias' (-Q_nom changes sign with u, psi does
  not; against a leak it cannot arbitrate: with the piston stopped the valve's flow is the
  leak's);
- **kinematic** (position sensor): with a measured velocity (``monitor.v_cutoff`` = 0)
  r = (z_k - z_k-1) / Ts - (v_k + v_k-1) / 2 [m/s]; with the velocity differenced from the
  encoder and low-passed at ``monitor.v_cutoff`` Hz (realism.v_from_z) r = v_k - v_hat_k,
  v_hat the same filter over the z the monitor receives: exactly 0 while the sensor is
  healthy. The check reads its low-pass (``monitor.kin_tau``) and r itself (a step);
- **force balance** (the mismatched DO, pressure sensor): sigma1_hat [N] minus its healthy
  baseline, an EW least-squares fit (``monitor.baseline_window``, frozen as above) on
  (1, z - z_mean, tanh(v_f / FRICTION_V)), v_f the velocity low-passed as the flow
  regressors' (``monitor.flow_tau``): a load, a spring and seal friction are learnt, a
  biased F = A P_L (absorbed by the DO into sigma1_hat) is a step. With the raw v the
  friction regressor followed a sliding-mode controller's chatter at a hold (BSMCDO's
  tuned gains on the ideal scurve: v +-30 mm/s at 30-250 Hz, the error within +-30 um),
  a +-1 square wave, and fitted the DO's response to it (its feedthrough kappa1 m v), not
  the friction: +4.2 N where the scenario's friction is -5 N tanh(v / 2 mm/s), an offset
  of 18-21 N on the next steady move (docs/faults.md section 3).
"""

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
import numpy.typing as npt
from eha_plant.dynamics import sign
from eha_plant.jit import jitable, njit

#: the residual state (residual_step): index of each value. CF, RHO, BIAS: the hypotheses'
#: estimates; KIN, KINF: raw and low-passed kinematic residual; Z, V, F, U: y_k-1, u_k-2;
#: HAS: a previous sample; PF, VF: low-passed F and v; VHAT: the velocity model; S1R: the
#: force-balance residual; SEE, SFF0-3, SFE0-3: the hypotheses' running sums; ESS0-3: their
#: explained sums of squares (0-2: phi, m, psi; 3: the commanded-flow LOE hypothesis, -Q_nom);
#: ZM: the force baseline's mean position; QF: the low-passed commanded flow Q_nom(u) (eq. 2)
(ST_CF, ST_RHO, ST_BIAS, ST_KIN, ST_KINF, ST_Z, ST_V, ST_F, ST_U, ST_HAS, ST_PF, ST_VF,
 ST_VHAT, ST_S1R, ST_SEE, ST_SFF, _s1, _s2, _s3, ST_SFE, _s5, _s6, _s7, ST_ESS, _s9, _s10,
 _s11, ST_ZM, ST_QF) = range(29)
ST_SIZE = 29
#: the commanded-flow LOE hypothesis' index among the hypotheses (ST_SFF + HYP_Q, ...)
HYP_Q = 3
#: check_values: the five checks (CHECKS order), then the three flow hypotheses' explained
#: sums of squares (alarm_step's isolation), then the commanded-flow LOE hypothesis'
#: estimate 1 - rho and its explained sum of squares (the saturated valve's tie-break)
RES_SIZE = 10
#: [m/s] velocity scale of the force baseline's friction regressor tanh(v_f / FRICTION_V)
#: (v_f: the low-passed velocity, ST_VF)
FRICTION_V = 1e-3
#: ridge of the baselines' scaled normal equations: the flow regressors are well excited
#: (light); the force regressors (1, z - z_mean, tanh v) are nearly collinear while the
#: piston holds or moves at one speed, where a light ridge lets the fit extrapolate (with 1,
#: z and 1e-6: a 55 N residual without a fault, BSMCDO on the ideal scurve)
REG_FLOW = 1e-6
REG_FORCE = 1e-3

FloatArray = npt.NDArray[np.float64]
_F = TypeVar('_F', bound=Callable[..., Any])


def compiled(f: _F) -> _F:
    """``f`` compiled by numba (``njit(cache=True)``, eha_plant.jit; plain Python without
    numba or with EHA_NO_JIT=1), the same signature for the type checker."""
    return cast(_F, cast(Any, njit)(cache=True)(f))


def inlined(f: _F) -> _F:
    """``f`` callable from compiled code (``jitable``, eha_plant.jit), the same signature
    for the type checker."""
    return cast(_F, cast(Any, jitable)(f))


@inlined
def monitor_state() -> tuple[FloatArray, FloatArray, FloatArray]:
    """(st, R, r): a fresh residual state (ST_*) and the two baselines' normal equations
    (R[0], r[0]: flow; R[1], r[1]: force balance)."""
    st = np.zeros(ST_SIZE)
    st[ST_RHO] = 1.0
    return st, np.zeros((2, 3, 3)), np.zeros((2, 3))


def _det3(a00: float, a01: float, a02: float, a10: float, a11: float, a12: float,
          a20: float, a21: float, a22: float) -> float:
    return (a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20)
            + a02 * (a10 * a21 - a11 * a20))


def _solve(R: FloatArray, r: FloatArray, reg: float) -> tuple[float, float, float]:
    """theta of the normal equations R theta = r (symmetric 3 x 3, upper triangle used):
    scaled to a unit diagonal (the regressors differ by orders of magnitude), ridge ``reg``
    on the scaled matrix, Cramer's rule; zeros before any data."""
    d0 = math.sqrt(R[0, 0]) or 1.0
    d1 = math.sqrt(R[1, 1]) or 1.0
    d2 = math.sqrt(R[2, 2]) or 1.0
    a00 = R[0, 0] / (d0 * d0) + reg
    a01 = R[0, 1] / (d0 * d1)
    a02 = R[0, 2] / (d0 * d2)
    a11 = R[1, 1] / (d1 * d1) + reg
    a12 = R[1, 2] / (d1 * d2)
    a22 = R[2, 2] / (d2 * d2) + reg
    b0, b1, b2 = r[0] / d0, r[1] / d1, r[2] / d2
    det = _det3(a00, a01, a02, a01, a11, a12, a02, a12, a22)
    t0 = _det3(b0, a01, a02, b1, a11, a12, b2, a12, a22) / det / d0
    t1 = _det3(a00, b0, a02, a01, b1, a12, a02, b2, a22) / det / d1
    t2 = _det3(a00, a01, b0, a01, a11, b1, a02, a12, b2) / det / d2
    return t0, t1, t2


def _baseline(R: FloatArray, r: FloatArray, f0: float, f1: float, f2: float, y: float,
              lam: float, learn: bool, reg: float) -> float:
    """The baseline's prediction of y from (f0, f1, f2) by the fit so far (ridge ``reg``,
    _solve), then (``learn``) one EW least-squares update of R (upper triangle), r in place.
    Returns y - prediction."""
    t0, t1, t2 = _solve(R, r, reg)
    e = y - (t0 * f0 + t1 * f1 + t2 * f2)
    if learn:
        f = (f0, f1, f2)
        for i in range(3):
            r[i] = lam * r[i] + y * f[i]
            for j in range(i, 3):
                R[i, j] = lam * R[i, j] + f[i] * f[j]
    return e


_det3 = compiled(_det3)
_solve = compiled(_solve)
_baseline = compiled(_baseline)


@inlined
def theta(st: FloatArray, i: int) -> float:
    """Flow hypothesis i's one-parameter EW least-squares estimate S_fe / S_ff (0 before
    its regressor has been non-zero): cf_hat, theta_m, bias_hat, 1 - rho of -Q_nom."""
    sff = st[ST_SFF + i]
    return st[ST_SFE + i] / sff if sff > 0.0 else 0.0


@inlined
def residual_step(st: FloatArray, R: FloatArray, r: FloatArray, z: float, v: float, F: float,
                  sigma1_hat: float, sigma2_hat: float, u_prev: float, freeze: bool,
                  K: float, A: float, Ps: float, ks: float, lam: float, ts: float,
                  kin_a: float, lam_b: float, flow_a: float, v_a: float) -> None:
    """One step of the residuals from y_k = (z [m], v [m/s], F [N]), sigma1_hat_k-1 [N],
    sigma2_hat_k-1 and u_k-1 [V], in place in ``st`` (ST_*; the baselines' R, r,
    monitor_state). The flow hypotheses pair sigma2_hat_k-1 with the state of k-1 and u_k-2
    (the input behind it); ``freeze``: the baselines do not learn (a flow check pending, an
    alarm latched). K = 4 A beta_e / Vc (eq. 7), lam, lam_b, kin_a, flow_a: the EW
    forgetting factors and low-pass poles (monitor.monitor_constants). The kinematic
    residual [m/s] (ST_KIN) and its first-order low-pass (ST_KINF); v_a > 0: the pole of the
    velocity filter (monitor.v_cutoff)."""
    learn = not freeze
    if st[ST_HAS] > 0.0:
        st[ST_PF] = flow_a * st[ST_PF] + (1.0 - flow_a) * st[ST_F]
        st[ST_VF] = flow_a * st[ST_VF] + (1.0 - flow_a) * st[ST_V]
        p_l = st[ST_PF] / A
        u2 = st[ST_U]
        f0 = -math.sqrt(abs(p_l)) * sign(p_l)
        f1 = -A * st[ST_VF]
        f2 = ks * math.sqrt(max(Ps - sign(u2) * p_l, 0.0))
        e = _baseline(R[0], r[0], f0, f1, f2, sigma2_hat / K, lam_b, learn, REG_FLOW)
        st[ST_SEE] = lam * st[ST_SEE] + e * e
        # the commanded flow Q_nom(u_k-2) at P_L,k-1 (eq. 2) [m^3/s], low-passed like v: a
        # valve that delivers rho Q_nom leaves the deficit q = (1 - rho) (-Q_nom), also when
        # it saturates and the piston hardly moves (m = -A v has nothing to fit then)
        p_r = st[ST_F] / A
        q_nom = ks * u2 * math.sqrt(max(Ps - sign(u2) * p_r, 0.0))
        st[ST_QF] = flow_a * st[ST_QF] + (1.0 - flow_a) * q_nom
        fs = (f0, f1, f2, -st[ST_QF])
        for i in range(4):
            fi = fs[i]
            st[ST_SFF + i] = lam * st[ST_SFF + i] + fi * fi
            st[ST_SFE + i] = lam * st[ST_SFE + i] + fi * e
            sff = st[ST_SFF + i]
            st[ST_ESS + i] = st[ST_SFE + i] * st[ST_SFE + i] / sff if sff > 0.0 else 0.0
        th1 = theta(st, 1)
        th2 = theta(st, 2)
        st[ST_CF] = theta(st, 0)
        st[ST_RHO] = 1.0 / (1.0 + th1) if th1 > -0.5 else 2.0
        st[ST_BIAS] = th2
        if learn:
            st[ST_ZM] = lam_b * st[ST_ZM] + (1.0 - lam_b) * st[ST_Z]
        # friction at the low-passed velocity (as the flow regressors'): a chatter of v
        # around a hold is no motion the DO's estimate of the friction follows
        st[ST_S1R] = _baseline(R[1], r[1], 1.0, st[ST_Z] - st[ST_ZM],
                               math.tanh(st[ST_VF] / FRICTION_V), sigma1_hat, lam_b, learn,
                               REG_FORCE)
        if v_a > 0.0:
            st[ST_VHAT] = v_a * st[ST_VHAT] + (1.0 - v_a) * ((z - st[ST_Z]) / ts)
            kin = v - st[ST_VHAT]
        else:
            kin = (z - st[ST_Z]) / ts - 0.5 * (v + st[ST_V])
        st[ST_KIN] = kin
        st[ST_KINF] = kin_a * st[ST_KINF] + (1.0 - kin_a) * kin
    else:
        st[ST_PF] = F
        st[ST_VF] = v
        st[ST_VHAT] = v
        st[ST_ZM] = z
    st[ST_Z] = z
    st[ST_V] = v
    st[ST_F] = F
    st[ST_U] = u_prev
    st[ST_HAS] = 1.0


@inlined
def check_values(st: FloatArray, out: FloatArray) -> None:
    """The five checks' residuals in CHECKS order, each compared with ``> threshold``:
    cf_hat [m^3/(s Pa^0.5)], 1 - rho_hat, |bias_hat| [V], |low-passed kinematic residual|
    [m/s], |sigma1_hat - its baseline| [N]; then the flow hypotheses' explained sums of
    squares, 0 for an estimate of the wrong sign (a negative leak, rho_hat > 1); then the
    commanded-flow LOE hypothesis' 1 - rho and its explained sum of squares (0 for
    1 - rho <= 0)."""
    out[0] = st[ST_CF]
    out[1] = 1.0 - st[ST_RHO]
    out[2] = abs(st[ST_BIAS])
    out[3] = abs(st[ST_KINF])
    out[4] = abs(st[ST_S1R])
    out[5] = st[ST_ESS] if st[ST_CF] > 0.0 else 0.0
    out[6] = st[ST_ESS + 1] if st[ST_RHO] < 1.0 else 0.0
    out[7] = st[ST_ESS + 2]
    thq = theta(st, HYP_Q)
    out[8] = thq
    out[9] = st[ST_ESS + HYP_Q] if thq > 0.0 else 0.0
