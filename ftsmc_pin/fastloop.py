r"""Compiled closed loop on a Pinocchio robot (issue 7), bit for bit the NumPy loop.

:func:`ftsmc_pin.simulate.simulate` runs here when the plant is a
:class:`~ftsmc_pin.robot.PerturbedRobot`, the model a :class:`~ftsmc_pin.robot.Robot` and the
controller the :class:`~ftsmc_pin.controllers.ftsmc.FTSMC` (finite-difference observer) or
:class:`~ftsmc_pin.controllers.boukattaya.Boukattaya` (``SimulationOptions.backend`` =
``"auto"``, the default, or ``"compiled"``); :func:`why_not` says why a run cannot. Inside the
loop everything but the Pinocchio calls is numba code: with one RK4 step per period and no
measurement noise, the Python loop makes per period the eight Pinocchio calls the floor of
``benchmarks/bench_sim.py`` makes (four ``aba``; ``crba``, ``nonLinearEffects``, Cholesky
``decompose`` and ``computeMinv``) and five kernel calls (with S substeps: 4S + 4 and 4S + 1;
noise adds the four nominal calls at the true state). The reference and τ_d are tabulated
before the loop: compiled for ``Sinusoids``, by ``sample(t)`` in Python for the other
trajectories of :mod:`ftsmc_pin.reference`.

**Same results, not similar ones.** The closed loop is chaotic at the level of rounding (one unit
in the last place of q(0) moves τ by 1.7e-7 N·m, tests/test_trajectory_pin.py), so the kernels
repeat the NumPy code's floating-point operations one by one, in the same order, and take the
transcendental functions from NumPy itself:

* +, −, ×, ÷, |x|, sign, min/max, clip and sqrt are IEEE operations: the same in numba (which,
  without ``fastmath``, neither reassociates nor fuses into FMA; ``error_model="numpy"`` keeps
  x/0 = ±inf) as in NumPy;
* tanh, x^y, sin and cos are *not* libm's in NumPy: on AVX-512 machines NumPy evaluates them with
  SVML, and libm's tanh differs from it on a third of the inputs, pow on 5 %. The kernels call
  NumPy's own inner loop of each ufunc (the function pointer NumPy registered for ``d->d`` /
  ``dd->d``, read from the ufunc object) with the strides NumPy passes: 8 bytes for arrays, 0
  for a Python-float exponent. (NumPy sends ``x ** 0.5`` to ``sqrt`` and ``x ** 2.0`` to
  ``square`` before its power loop; the power loop with a stride-0 exponent of 0.5 or 2 gives
  the same bits, which :func:`check` verifies);
* products go to the BLAS routines NumPy's ``@`` uses, through numba's ``np.dot``: ``dgemv``
  for a matrix and a vector, ``ddot`` for a one-row matrix or two vectors. numba calls SciPy's
  OpenBLAS build, NumPy its own; their results agree here, and :func:`why_not` probes every
  matrix shape a run uses before running it (an (nv, 1) matrix, where NumPy calls no BLAS,
  is one exact product per row either way).

:func:`check` verifies all of this at first use on random inputs (each ufunc loop against the
ufunc, ``x ** a`` for Python floats a, products against ``@`` and ``x.dot(x)``); if any bit
differs the compiled loop is declared unavailable and ``"auto"`` uses the NumPy loop. A run that
meets anything unusual (a non-finite Ξ2, G(x), command or stage state) is re-run by the NumPy
loop, which then ends it exactly as it does ("diverged", or the error of a first update).
"""

from __future__ import annotations

import ctypes
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .interfaces import FloatArray
from .result import ARRAY_FIELDS

try:
    from llvmlite import ir
    from numba import carray, njit, types
    from numba.core import cgutils
    from numba.extending import intrinsic

    _IMPORT_ERROR = ""
except ImportError as _error:  # pragma: no cover - numba is a dependency
    _IMPORT_ERROR = f"numba is not importable ({_error}); install it with `pip install numba`"

# --------------------------------------------------------------------------------------------
# NumPy's own ufunc inner loops


def _ufunc_loop(ufunc: np.ufunc, types_: str) -> tuple[int, int]:
    """Address of the inner loop NumPy registered for ``ufunc`` on ``types_`` (e.g. ``"dd"``
    for d->d) and of its data pointer.

    Reads the legacy fields of ``PyUFuncObject`` (numpy/ufuncobject.h): after ``PyObject_HEAD``
    come ``int nin, nout, nargs, identity``, ``functions``, ``data``, ``int ntypes``, an int,
    ``name`` and ``types``. The ints are checked against what the Python object says before any
    pointer is followed, then the name and the whole type table, so a different layout raises
    instead of returning a wrong pointer.
    """
    head = 2 * ctypes.sizeof(ctypes.c_void_p)  # ob_refcnt, ob_type
    if ctypes.sizeof(ctypes.c_void_p) != 8 or object.__basicsize__ != head:
        raise RuntimeError("the compiled loop needs a 64-bit CPython with the usual object header")
    base = id(ufunc)
    nin, nout, nargs, _ = (ctypes.c_int * 4).from_address(base + head)
    ntypes = ctypes.c_int.from_address(base + head + 32).value
    if (nin, nout, nargs, ntypes) != (ufunc.nin, ufunc.nout, ufunc.nargs, ufunc.ntypes):
        raise RuntimeError(f"unexpected layout of the ufunc object {ufunc.__name__}")
    functions = ctypes.c_void_p.from_address(base + head + 16).value
    data = ctypes.c_void_p.from_address(base + head + 24).value
    name = ctypes.c_char_p.from_address(base + head + 40).value  # read once the ints match
    table = ctypes.c_void_p.from_address(base + head + 48).value
    if name is None or name.decode() != ufunc.__name__ or not (functions and table):
        raise RuntimeError(f"unexpected layout of the ufunc object {ufunc.__name__}")
    codes = (ctypes.c_char * (ntypes * nargs)).from_address(table).raw
    expected = b"".join(
        bytes(np.dtype(c).num for c in sig.replace("->", "")) for sig in ufunc.types
    )
    if codes != expected:
        raise RuntimeError(f"unexpected type table in the ufunc object {ufunc.__name__}")
    want = bytes(np.dtype(c).num for c in types_)
    for i in range(ntypes):
        if codes[i * nargs : (i + 1) * nargs] == want:
            fn = ctypes.c_void_p.from_address(functions + 8 * i).value
            ptr = ctypes.c_void_p.from_address(data + 8 * i).value if data else 0
            if not fn:
                break
            return int(fn), int(ptr or 0)
    raise RuntimeError(f"NumPy has no {types_!r} loop for {ufunc.__name__}")


# Slots of the int64 array ``iv`` handed to every kernel.
_TANH, _POW, _SIN, _COS = 0, 2, 4, 6  # (loop, data) address pairs
_N_SIMPLE, _N_CONT, _NV, _NQ, _NSTEPS, _SUBSTEPS = 8, 9, 10, 11, 12, 13
_FB, _TAB, _LOG = 14, 15, 16  # addresses of the float buffer, the table and the log block
_IDX = 17  # then simple_q, simple_v, cont_q, cont_v


def _loop_addresses() -> np.ndarray:
    out = np.zeros(_N_SIMPLE, dtype=np.int64)
    for slot, (ufunc, sig) in (
        (_TANH, (np.tanh, "dd")),
        (_POW, (np.power, "ddd")),
        (_SIN, (np.sin, "dd")),
        (_COS, (np.cos, "dd")),
    ):
        out[slot], out[slot + 1] = _ufunc_loop(ufunc, sig)
    return out


if not _IMPORT_ERROR:

    def _emit_loop_call(context, builder, fn, data, arrays, scalar=-1):
        """Call ``fn(args, dimensions, steps, data)`` on the 1-D arrays (n = last one's size);
        operand ``scalar`` gets stride 0, as NumPy passes a broadcast Python scalar."""
        i64 = ir.IntType(64)
        i8p = ir.IntType(8).as_pointer()
        argv = cgutils.alloca_once(builder, i8p, size=len(arrays))
        steps = cgutils.alloca_once(builder, i64, size=len(arrays))
        dims = cgutils.alloca_once(builder, i64, size=1)
        n = None
        for j, (aryty, value) in enumerate(arrays):
            ary = context.make_array(aryty)(context, builder, value)
            builder.store(builder.bitcast(ary.data, i8p), builder.gep(argv, [ir.Constant(i64, j)]))
            stride = cgutils.unpack_tuple(builder, ary.strides, 1)[0]
            if j == scalar:
                stride = ir.Constant(i64, 0)
            builder.store(stride, builder.gep(steps, [ir.Constant(i64, j)]))
            n = cgutils.unpack_tuple(builder, ary.shape, 1)[0]
        builder.store(n, dims)
        fnty = ir.FunctionType(
            ir.VoidType(), [i8p.as_pointer(), i64.as_pointer(), i64.as_pointer(), i8p]
        )
        callee = builder.inttoptr(fn, fnty.as_pointer())
        builder.call(callee, [argv, dims, steps, builder.inttoptr(data, i8p)])

    @intrinsic
    def _unary_loop(typingctx, fn, data, x, out):
        """out = ufunc(x) by NumPy's inner loop at address ``fn``."""
        sig = types.void(types.int64, types.int64, x, out)

        def codegen(context, builder, signature, args):
            _emit_loop_call(context, builder, args[0], args[1], [(x, args[2]), (out, args[3])])
            return context.get_dummy_value()

        return sig, codegen

    @intrinsic
    def _binary_loop(typingctx, fn, data, x, y, out):
        """out = ufunc(x, y) by NumPy's inner loop at address ``fn``."""
        sig = types.void(types.int64, types.int64, x, y, out)

        def codegen(context, builder, signature, args):
            _emit_loop_call(
                context,
                builder,
                args[0],
                args[1],
                [(x, args[2]), (y, args[3]), (out, args[4])],
            )
            return context.get_dummy_value()

        return sig, codegen

    @intrinsic
    def _scalar_power_loop(typingctx, fn, data, x, y, out):
        """out = x ** y[0] by NumPy's power loop with y broadcast (stride 0): the bits of
        ``x ** a`` for a Python float ``a`` (NumPy sends a = 0.5 and 2 to sqrt and square
        first; the loop's own paths for a stride-0 exponent give the same results, checked by
        :func:`check`)."""
        sig = types.void(types.int64, types.int64, x, y, out)

        def codegen(context, builder, signature, args):
            operands = [(x, args[2]), (y, args[3]), (out, args[4])]
            _emit_loop_call(context, builder, args[0], args[1], operands, scalar=1)
            return context.get_dummy_value()

        return sig, codegen

    @intrinsic
    def _f64_pointer(typingctx, address):
        """The float64 pointer at an integer address."""
        sig = types.CPointer(types.float64)(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

        return sig, codegen

    # error_model="numpy": x / 0 gives ±inf or NaN as in NumPy (numba would raise by default).
    jit = njit(cache=True, nogil=True, error_model="numpy")
else:  # pragma: no cover

    def jit(fn):
        return fn


# --------------------------------------------------------------------------------------------
# Workspace layout: rows of the (rows, nv) float array ``w``

# state, measurement, commands, stages
(Q, V, QM, VM, TAU, TAUCMD, TAUD, U, UF, VS, A1, A2, A3, A4, Q2, V2, Q3, V3, Q4, V4, UMID,
 G, GT, XI2HAT, THETA1, THETA1HAT, THETA1TILDE, DHAT, XI2PREV, DRIFTPREV, ALPHA6, UA, UB, S,
 XI1, XI2, DRIFT, T0, T1, T2, T3, T4, T5) = range(43)  # fmt: skip
# gains (sliding, observer, plant) and the torque limit
(THETA1G, THETA2G, OMEGA, NU1, ALPHA4, ALPHA5, ALPHA6STAR, P2, LAMBDA2, MU2, C1, C2, C3, C4,
 ETA, THETA1OMEGA, OMEGAM1, THETA2NU1, ONEPC1, L1, L2, L3, ALPHA1, ALPHA2, ALPHA3, P1, LAMBDA1,
 MU1, UPSILON, LIN, VISC, COUL, LIMIT, THETA1HAT0) = range(43, 77)  # fmt: skip
# Boukattaya et al.'s adaptive gains b̂_0, b̂_1, b̂_2 (Eq. 57)
BHAT0, BHAT1, BHAT2 = range(77, 80)
N_ROWS = 80
# matrices of the (4, nv, nv) array ``mat``
HINV, MINV, HPREV, MINVT = range(4)
# configurations of the (5, nq) array ``cfg``: nominal at the measured / true state, the plant's
# next ``aba``, and two scratch rows
PN, PT, PS, TMPIN, TMPOUT = range(5)
# scalars of the float array ``sc``
(DT, H, HALF, SIXTH, TOBS, EPS, BLOWUP, HDL, F_EQ22, F_SMOOTH, F_HDL, F_FRICTION, F_LIMIT,
 F_NOISY, TSTART, SIMDT) = range(16)  # fmt: skip
# Boukattaya et al.'s gains and the products its update forms (Python floats, as it does)
(B_ALPHA, B_BETA, B_2MB, B_AM1, B_BM1, B_B1, B_B2, B_B1A, B_B2B, B_K, B_XI, B_BL, B_DTL0,
 B_DTL1, B_DTL2) = range(16, 31)  # fmt: skip
N_SCALARS = 31
# per-step rows of the (n + 1, rows, nv) table ``tab``: reference, noise, then τ_d at
# t + i·h (start), t + i·h + h/2 (mid) and t + i·h + h (end) for each substep i
QDES, VDES, ADES, NOISEQ, NOISEV, TD = range(6)
# rows of the (13, n + 1, nv) log block: every array of a Result but the time
LOGGED = ARRAY_FIELDS[1:]
(LOG_Q, LOG_V, LOG_QDES, LOG_VDES, LOG_ADES, LOG_TAU, LOG_TAUCMD, LOG_TAUD, LOG_A, LOG_S,
 LOG_DHAT, LOG_DTRUE, LOG_OBS) = (
    LOGGED.index(name)
    for name in ("q", "v", "q_des", "v_des", "a_des", "tau", "tau_cmd", "tau_d", "a", "s",
                 "d_hat", "d_true", "obs_error")
)  # fmt: skip
# kernel return codes
OK, DONE, DIVERGED, BLOWN_UP, REPLAY = range(5)


@jit
def _matvec(a, x, out):
    """out = a @ x as NumPy's matmul computes it: BLAS ``ddot`` for a one-row matrix, BLAS
    ``dgemv`` otherwise (numba's ``np.dot`` of two vectors / of a matrix and a vector)."""
    if a.shape[0] == 1:
        out[0] = np.dot(a[0], x)
    else:
        np.dot(a, x, out)


@jit
def _chi_power(x, p, lam, mu, base, expo, out, fn, data):
    """out = χ(x)^φ(x) = |x + sign x| ** ((p + λx²) / (1 + μx²)) (Eq. 10, 18), as the
    observer's ``_error_rate`` and the FTSMC's ``_reaching`` compute it; base and expo are
    scratch."""
    for i in range(x.size):
        x2 = x[i] * x[i]
        base[i] = abs(x[i] + _sign(x[i]))
        expo[i] = (p[i] + lam[i] * x2) / (1.0 + mu[i] * x2)
    _binary_loop(fn, data, base, expo, out)


@jit
def _sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return x  # NaN


@jit
def _finite(x):
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return False
    return True


@jit
def _configuration(q, out, iv, cfg):
    """Robot._configuration_unchecked: simple joints copied, continuous ones to (cos, sin)."""
    n_simple = iv[_N_SIMPLE]
    n_cont = iv[_N_CONT]
    base = _IDX
    for j in range(n_simple):
        out[iv[base + j]] = q[iv[base + n_simple + j]]
    if n_cont:
        cq = base + 2 * n_simple
        cv = cq + n_cont
        angles = cfg[TMPIN, :n_cont]  # scratch rows
        trig = cfg[TMPOUT, :n_cont]
        for j in range(n_cont):
            angles[j] = q[iv[cv + j]]
        _unary_loop(iv[_COS], iv[_COS + 1], angles, trig)
        for j in range(n_cont):
            out[iv[cq + j]] = trig[j]
        _unary_loop(iv[_SIN], iv[_SIN + 1], angles, trig)
        for j in range(n_cont):
            out[iv[cq + j] + 1] = trig[j]


@jit
def _plant_input(w, u_row, v_row, sc, iv):
    """UF = u + (−viscous·v − coulomb·tanh(v/ε)) (PerturbedRobot._forward_dynamics_unchecked)."""
    nv = w.shape[1]
    if sc[F_FRICTION] == 0.0:
        for i in range(nv):
            w[UF, i] = w[u_row, i]
        return
    direction = w[T5]
    if sc[EPS] > 0.0:
        arg = w[T4]
        for i in range(nv):
            arg[i] = w[v_row, i] / sc[EPS]
        _unary_loop(iv[_TANH], iv[_TANH + 1], arg, direction)
    else:
        for i in range(nv):
            direction[i] = _sign(w[v_row, i])
    for i in range(nv):
        w[UF, i] = w[u_row, i] + (-w[VISC, i] * w[v_row, i] - w[COUL, i] * direction[i])


@jit
def _prepare_stage(w, cfg, sc, iv, q_row, v_row, u_row):
    """The inputs of the next ``aba``: configuration of q_row, velocity v_row, torque u_row
    plus friction."""
    _configuration(w[q_row], cfg[PS], iv, cfg)
    for i in range(w.shape[1]):
        w[VS, i] = w[v_row, i]
    _plant_input(w, u_row, v_row, sc, iv)


@jit
def _measure(k, w, cfg, sc, iv, tab):
    """q_meas, v_meas at step k and the nominal model's configuration(s) for them."""
    nv = w.shape[1]
    if sc[F_NOISY] != 0.0:
        for i in range(nv):
            w[QM, i] = w[Q, i] + tab[k, NOISEQ, i]
            w[VM, i] = w[V, i] + tab[k, NOISEV, i]
        _configuration(w[Q], cfg[PT], iv, cfg)
    else:
        for i in range(nv):
            w[QM, i] = w[Q, i]
            w[VM, i] = w[V, i]
    _configuration(w[QM], cfg[PN], iv, cfg)


@jit
def _arrays(iv):
    """The workspace ``w``, matrices ``mat``, configurations ``cfg``, scalars ``sc`` (views of
    the one float buffer of :func:`buffer`), the table ``tab`` and the log block, rebuilt from
    the addresses in ``iv`` (one argument instead of six; the Python loop keeps them alive)."""
    nv = iv[_NV]
    nq = iv[_NQ]
    n = iv[_NSTEPS]
    o1 = N_ROWS * nv
    o2 = o1 + 4 * nv * nv
    o3 = o2 + 5 * nq
    fb = iv[_FB]
    return (
        carray(_f64_pointer(fb), (N_ROWS, nv)),
        carray(_f64_pointer(fb + 8 * o1), (4, nv, nv)),
        carray(_f64_pointer(fb + 8 * o2), (5, nq)),
        carray(_f64_pointer(fb + 8 * o3), (N_SCALARS,)),
        carray(_f64_pointer(iv[_TAB]), (n + 1, TD + 3 * iv[_SUBSTEPS], nv)),
        carray(_f64_pointer(iv[_LOG]), (13, n + 1, nv)),
    )


def buffer(nv: int, nq: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A zeroed float buffer and its (w, mat, cfg, sc) views, as :func:`_arrays` cuts them."""
    o1 = N_ROWS * nv
    o2 = o1 + 4 * nv * nv
    o3 = o2 + 5 * nq
    fb = np.zeros(o3 + N_SCALARS)
    return (
        fb,
        fb[:o1].reshape(N_ROWS, nv),
        fb[o1:o2].reshape(4, nv, nv),
        fb[o2:o3].reshape(5, nq),
        fb[o3:],
    )


@jit
def measure(k, iv):
    """:func:`_measure` for the first step (later ones are prepared by the last stage)."""
    w, mat, cfg, sc, tab, log = _arrays(iv)
    _measure(k, w, cfg, sc, iv, tab)


@jit
def _nominal(m, nle, minv, mat, mat_hinv, mat_minv, g_row, w):
    """Robot.terms: h_inv = M mirrored from its upper triangle, h = M⁻¹, g = −(M⁻¹ @ nle)."""
    nv = w.shape[1]
    hinv = mat[mat_hinv]
    hm = mat[mat_minv]
    for i in range(nv):
        for j in range(nv):
            hinv[i, j] = m[i, j] if j >= i else m[j, i]
            hm[i, j] = minv[i, j]
    prod = w[T0]
    _matvec(hm, nle, prod)
    for i in range(nv):
        w[g_row, i] = -prod[i]


@jit
def control(k, m, nle, minv, iv):
    """:func:`control_noisy` without measurement noise (the logger's terms are the
    controller's): fewer arguments to pass every period."""
    return control_noisy(k, m, nle, minv, m, nle, minv, iv)


@jit
def control_noisy(k, m, nle, minv, m_t, nle_t, minv_t, iv):
    """FTSMC.update (with FVECDO.update) at step k, the saturation, u = τ + τ_d, the logs of
    the controller's signals and the inputs of the first RK4 stage.

    Returns OK, or REPLAY (non-finite Ξ2, G or u: the NumPy loop decides how the run ends).
    """
    w, mat, cfg, sc, tab, log = _arrays(iv)
    t = k * sc[SIMDT]  # as the NumPy loop computes it
    nv = w.shape[1]
    pw = iv[_POW]
    pwd = iv[_POW + 1]
    th_fn = iv[_TANH]
    th_d = iv[_TANH + 1]
    _terms(m, nle, minv, m_t, nle_t, minv_t, w, mat, sc)
    for i in range(nv):
        w[XI1, i] = w[QM, i] - tab[k, QDES, i]
        w[XI2, i] = w[VM, i] - tab[k, VDES, i]
        w[DRIFT, i] = w[G, i] - tab[k, ADES, i]
    if not (_finite(w[XI2]) and _finite(w[DRIFT])):
        return REPLAY
    dt = sc[DT]
    # ---- FVECDO.update
    if k == 0:
        for i in range(nv):
            w[XI2HAT, i] = w[XI2, i]
            w[THETA1, i] = w[XI2, i] - w[XI2HAT, i]
            w[THETA1HAT, i] = w[THETA1HAT0, i]
            w[THETA1TILDE, i] = w[THETA1, i] - w[THETA1HAT, i]
            w[DHAT, i] = 0.0
    else:
        input_prev = w[T1]
        _matvec(mat[HPREV], w[TAU], input_prev)  # h(x_{k−1}) τ_{k−1}
        # _error_rate(Θ̃1[k−1])
        x = w[THETA1TILDE]
        base = w[T2]
        expo = w[T3]
        power = w[T4]
        _chi_power(x, w[P1], w[LAMBDA1], w[MU1], base, expo, power, pw, pwd)
        for i in range(nv):
            base[i] = abs(x[i])
        _binary_loop(pw, pwd, base, w[UPSILON], expo)  # |x|^Υ into expo
        for i in range(nv):
            sx = _sign(x[i])
            correction = (
                w[LIN, i] * x[i] + w[ALPHA1, i] * power[i] * sx + w[ALPHA3, i] * (expo[i] * sx)
            )
            theta1_prev = w[THETA1, i]
            theta1_hat_prev = w[THETA1HAT, i]
            w[XI2HAT, i] = w[XI2HAT, i] + dt * (-w[L1, i] * w[XI2HAT, i] + input_prev[i])
            w[THETA1, i] = w[XI2, i] - w[XI2HAT, i]
            delta = w[THETA1, i] - theta1_prev
            w[THETA1HAT, i] = theta1_hat_prev + delta + dt * correction
            w[THETA1TILDE, i] = w[THETA1, i] - w[THETA1HAT, i]
            w[DHAT, i] = (
                w[L1, i] * theta1_hat_prev + delta / dt - w[L1, i] * w[XI2PREV, i] - w[DRIFTPREV, i]
            )
    for i in range(nv):
        w[XI2PREV, i] = w[XI2, i]
        w[DRIFTPREV, i] = w[DRIFT, i]
    hp = mat[HPREV]
    hm = mat[MINV]
    for i in range(nv):
        for j in range(nv):
            hp[i, j] = hm[i, j]
    # ---- FTSMC.update
    if k == 0:
        sc[TSTART] = t
    elapsed = t - sc[TSTART]
    if elapsed <= sc[TOBS]:
        for i in range(nv):
            w[ALPHA6, i] = w[ALPHA6STAR, i] + abs(w[DHAT, i]) + w[ETA, i]
    else:
        for i in range(nv):
            w[ALPHA6, i] = w[ALPHA6STAR, i]
    abs_xi1 = w[T0]
    arg = w[T1]
    th = w[T2]
    pw_a = w[T3]
    for i in range(nv):
        abs_xi1[i] = abs(w[XI1, i])
        arg[i] = w[XI1, i] / w[NU1, i]
    _unary_loop(th_fn, th_d, arg, th)
    _binary_loop(pw, pwd, abs_xi1, w[OMEGA], pw_a)
    for i in range(nv):
        w[S, i] = w[XI2, i] + w[THETA1G, i] * (pw_a[i] * _sign(w[XI1, i])) + w[THETA2G, i] * th[i]
    _binary_loop(pw, pwd, abs_xi1, w[OMEGAM1], pw_a)
    for i in range(nv):
        rate = (
            w[THETA1OMEGA, i] * pw_a[i] * w[XI2, i]
            + w[THETA2NU1, i] * (1.0 - th[i] * th[i]) * w[XI2, i]
        )
        w[UA, i] = w[DRIFT, i] + w[DHAT, i] + rate
    # ---- FTSMC._reaching(s)
    s = w[S]
    base = w[T0]
    expo = w[T1]
    power = w[T2]
    _chi_power(s, w[P2], w[LAMBDA2], w[MU2], base, expo, power, pw, pwd)
    if sc[F_HDL] != 0.0:
        limit = sc[HDL]
        for i in range(nv):
            p = power[i]
            power[i] = p if (p <= limit or p != p) else limit
    if sc[F_EQ22] != 0.0:
        for i in range(nv):
            sgn = _sign(s[i])
            w[UB, i] = w[ALPHA4, i] * power[i] * sgn + w[ALPHA5, i] * s[i] + w[ALPHA6, i] * sgn
    else:
        smooth = w[T3]
        for i in range(nv):
            arg[i] = s[i] / w[NU1, i]
        _unary_loop(th_fn, th_d, arg, smooth)
        abs_s = w[T4]
        psi_pow = w[T5]
        for i in range(nv):
            abs_s[i] = abs(s[i])
        _binary_loop(pw, pwd, abs_s, w[C3], psi_pow)
        for i in range(nv):
            first = smooth[i] if sc[F_SMOOTH] != 0.0 else _sign(s[i])
            psi_s = (w[ONEPC1, i] - 1.0 / (1.0 + w[C2, i] * psi_pow[i])) * w[C4, i]
            w[UB, i] = psi_s * power[i] * first + w[ALPHA5, i] * s[i] + w[ALPHA6, i] * smooth[i]
    total = w[T0]
    for i in range(nv):
        total[i] = w[UA, i] + w[UB, i]
    _matvec(mat[HINV], total, w[T1])
    for i in range(nv):
        w[TAUCMD, i] = -w[T1, i]
    return _command(k, w, cfg, sc, iv, tab, log)


@jit
def _terms(m, nle, minv, m_t, nle_t, minv_t, w, mat, sc):
    """The nominal terms at the measured state (and the logger's at the true one)."""
    _nominal(m, nle, minv, mat, HINV, MINV, G, w)
    if sc[F_NOISY] != 0.0:
        # the logger's terms at the true state: g into GT, h into MINVT (its h_inv is unused)
        _nominal(m_t, nle_t, minv_t, mat, MINVT, MINVT, GT, w)
    else:  # the logger's terms are the controller's (same state)
        for i in range(w.shape[1]):
            w[GT, i] = w[G, i]


@jit
def _command(k, w, cfg, sc, iv, tab, log):
    """The simulator's part of a period once the controller wrote TAUCMD: saturation, τ_d,
    u = τ + τ_d, the logs of step k and the inputs of the first RK4 stage."""
    nv = w.shape[1]
    for i in range(nv):
        tau_cmd = w[TAUCMD, i]
        if sc[F_LIMIT] != 0.0:
            lo = -w[LIMIT, i]
            hi = w[LIMIT, i]
            if tau_cmd == tau_cmd:  # np.clip keeps NaN
                tau_cmd = lo if tau_cmd < lo else tau_cmd
                tau_cmd = hi if tau_cmd > hi else tau_cmd
        w[TAU, i] = tau_cmd
        w[TAUD, i] = tab[k, TD, i]
        w[U, i] = w[TAU, i] + w[TAUD, i]
    if not _finite(w[U]):
        return REPLAY
    for i in range(nv):
        log[LOG_Q, k, i] = w[Q, i]
        log[LOG_V, k, i] = w[V, i]
        log[LOG_QDES, k, i] = tab[k, QDES, i]
        log[LOG_VDES, k, i] = tab[k, VDES, i]
        log[LOG_ADES, k, i] = tab[k, ADES, i]
        log[LOG_TAU, k, i] = w[TAU, i]
        log[LOG_TAUCMD, k, i] = w[TAUCMD, i]
        log[LOG_TAUD, k, i] = w[TAUD, i]
        log[LOG_S, k, i] = w[S, i]
        log[LOG_DHAT, k, i] = w[DHAT, i]
        log[LOG_OBS, k, i] = w[THETA1TILDE, i]
    # The first stage's configuration is that of the true q, which _measure already computed
    # (PT with noise, PN without: then q_meas is q); copy it rather than recompute cos, sin.
    source = cfg[PT] if sc[F_NOISY] != 0.0 else cfg[PN]
    for j in range(cfg.shape[1]):
        cfg[PS, j] = source[j]
    for i in range(nv):
        w[VS, i] = w[V, i]
    _plant_input(w, U, V, sc, iv)
    return OK


@jit
def boukattaya(k, m, nle, minv, iv):
    """:func:`boukattaya_noisy` without measurement noise."""
    return boukattaya_noisy(k, m, nle, minv, m, nle, minv, iv)


@jit
def boukattaya_noisy(k, m, nle, minv, m_t, nle_t, minv_t, iv):
    """Boukattaya.update (Eq. 55–57) at step k, then the simulator's part (:func:`_command`).

    Returns OK, or REPLAY (non-finite u: the NumPy loop decides how the run ends).
    """
    w, mat, cfg, sc, tab, log = _arrays(iv)
    nv = w.shape[1]
    pw = iv[_POW]
    pwd = iv[_POW + 1]
    _terms(m, nle, minv, m_t, nle_t, minv_t, w, mat, sc)
    e = w[XI1]
    e_dot = w[XI2]
    for i in range(nv):
        e[i] = w[QM, i] - tab[k, QDES, i]
        e_dot[i] = w[VM, i] - tab[k, VDES, i]
    abs_e = w[T0]
    abs_edot = w[T1]
    for i in range(nv):
        abs_e[i] = abs(e[i])
        abs_edot[i] = abs(e_dot[i])
    # Eq. 55: s = e + b1·sig(e)^α + b2·sig(ė)^β
    pe = w[T2]
    pv = w[T3]
    _scalar_power_loop(pw, pwd, abs_e, sc[B_ALPHA : B_ALPHA + 1], pe)
    _scalar_power_loop(pw, pwd, abs_edot, sc[B_BETA : B_BETA + 1], pv)
    s = w[S]
    for i in range(nv):
        s[i] = e[i] + sc[B_B1] * (pe[i] * _sign(e[i])) + sc[B_B2] * (pv[i] * _sign(e_dot[i]))
    q_norm = math.sqrt(np.dot(w[QM], w[QM]))  # np.linalg.norm: sqrt(q·q), BLAS ddot
    v_norm_sq = np.dot(w[VM], w[VM])
    switch = w[T4]
    if sc[B_BL] > 0.0:
        arg = w[T5]
        for i in range(nv):
            arg[i] = s[i] / sc[B_BL]
        _unary_loop(iv[_TANH], iv[_TANH + 1], arg, switch)
    else:
        for i in range(nv):
            switch[i] = _sign(s[i])
    # Eq. 56 divided by M_0
    _scalar_power_loop(pw, pwd, abs_edot, sc[B_2MB : B_2MB + 1], pe)  # |ė|^(2−β)
    _scalar_power_loop(pw, pwd, abs_e, sc[B_AM1 : B_AM1 + 1], pv)  # |e|^(α−1)
    accel = w[T5]
    for i in range(nv):
        gain = w[BHAT0, i] + w[BHAT1, i] * q_norm + w[BHAT2, i] * v_norm_sq + sc[B_XI]
        equivalent = pe[i] * _sign(e_dot[i]) * (1.0 + sc[B_B1A] * pv[i]) / sc[B_B2B]
        accel[i] = tab[k, ADES, i] - w[G, i] - equivalent - (sc[B_K] * s[i] + gain * switch[i])
    _matvec(mat[HINV], accel, w[TAUCMD])
    # Eq. 57, forward Euler
    _scalar_power_loop(pw, pwd, abs_edot, sc[B_BM1 : B_BM1 + 1], pe)  # |ė|^(β−1)
    for i in range(nv):
        rate = abs(s[i]) * pe[i]
        w[BHAT0, i] += sc[B_DTL0] * rate
        w[BHAT1, i] += sc[B_DTL1] * rate * q_norm
        w[BHAT2, i] += sc[B_DTL2] * rate * v_norm_sq
    return _command(k, w, cfg, sc, iv, tab, log)


@jit
def stage(j, k, i, a, iv):
    """After the ``aba`` of RK4 stage ``j`` (1–4) of substep ``i`` of step ``k``: store q̈ and
    prepare the next ``aba`` (``simulate._rk4_hold``), or finish the period.

    Returns OK; DONE after the logs of the last step; DIVERGED (non-finite τ or q̈ at step k,
    logged); BLOWN_UP (|state| beyond the limit after the period); REPLAY (a non-finite
    state: the NumPy loop decides how the run ends).
    """
    w, mat, cfg, sc, tab, log = _arrays(iv)
    nv = w.shape[1]
    n = iv[_NSTEPS]
    substeps = iv[_SUBSTEPS]
    h = sc[H]
    half = sc[HALF]
    row = TD + i
    if j == 1:
        for r in range(nv):
            w[A1, r] = a[r]
        if i == 0:
            hm_t = mat[MINVT] if sc[F_NOISY] != 0.0 else mat[MINV]
            prod = w[T0]
            _matvec(hm_t, w[TAU], prod)
            for r in range(nv):
                log[LOG_A, k, r] = a[r]
                log[LOG_DTRUE, k, r] = a[r] - w[GT, r] - prod[r]
            if not (_finite(w[TAU]) and _finite(w[A1])):
                return DIVERGED
            if k == n:
                return DONE
        for r in range(nv):
            w[Q2, r] = w[Q, r] + half * w[V, r]
            w[V2, r] = w[V, r] + half * w[A1, r]
            w[UMID, r] = w[TAU, r] + tab[k, row + substeps, r]
        _prepare_stage(w, cfg, sc, iv, Q2, V2, UMID)
        return OK
    if j == 2:
        for r in range(nv):
            w[A2, r] = a[r]
            w[Q3, r] = w[Q, r] + half * w[V2, r]
            w[V3, r] = w[V, r] + half * w[A2, r]
        _prepare_stage(w, cfg, sc, iv, Q3, V3, UMID)
        return OK
    if j == 3:
        for r in range(nv):
            w[A3, r] = a[r]
            w[Q4, r] = w[Q, r] + h * w[V3, r]
            w[V4, r] = w[V, r] + h * w[A3, r]
            w[U, r] = w[TAU, r] + tab[k, row + 2 * substeps, r]
        _prepare_stage(w, cfg, sc, iv, Q4, V4, U)
        return OK
    sixth = sc[SIXTH]
    for r in range(nv):
        w[A4, r] = a[r]
        w[Q, r] = w[Q, r] + sixth * (w[V, r] + 2.0 * w[V2, r] + 2.0 * w[V3, r] + w[V4, r])
        w[V, r] = w[V, r] + sixth * (w[A1, r] + 2.0 * w[A2, r] + 2.0 * w[A3, r] + w[A4, r])
    if not (_finite(w[Q]) and _finite(w[V])):
        return REPLAY
    if i + 1 < substeps:
        for r in range(nv):
            w[U, r] = w[TAU, r] + tab[k, row + 1, r]
        _prepare_stage(w, cfg, sc, iv, Q, V, U)
        return OK
    blowup = sc[BLOWUP]
    for r in range(nv):
        if abs(w[Q, r]) > blowup or abs(w[V, r]) > blowup:
            return BLOWN_UP
    if k + 1 <= n:
        _measure(k + 1, w, cfg, sc, iv, tab)
    return OK


@jit
def sinusoid_rows(times, omega, phase, a_q, offset, a_v, a_a, out, col_q, col_v, col_a, iv):
    """Sinusoids.sample (or .value when col_v < 0) at each time, into out[:, col_*]."""
    n_terms = omega.size
    theta = np.empty(n_terms)
    s = np.empty(n_terms)
    c = np.empty(n_terms)
    row = np.empty(out.shape[2])
    for k in range(times.size):
        t = times[k]
        for j in range(n_terms):
            theta[j] = omega[j] * t
        for j in range(n_terms):
            theta[j] += phase[j]
        _unary_loop(iv[_SIN], iv[_SIN + 1], theta, s)
        _matvec(a_q, s, row)
        for r in range(row.size):
            out[k, col_q, r] = row[r] + offset[r]
        if col_v >= 0:
            _unary_loop(iv[_COS], iv[_COS + 1], theta, c)
            _matvec(a_v, c, row)
            for r in range(row.size):
                out[k, col_v, r] = row[r]
            _matvec(a_a, s, row)
            for r in range(row.size):
                out[k, col_a, r] = row[r]


@jit
def probe_unary(fn, data, x, out):
    _unary_loop(fn, data, x, out)


@jit
def probe_binary(fn, data, x, y, out):
    _binary_loop(fn, data, x, y, out)


@jit
def probe_scalar_power(fn, data, x, a, out):
    _scalar_power_loop(fn, data, x, a, out)


@jit
def probe_vdot(x):
    return np.dot(x, x)


@jit
def probe_dot(a, x, out):
    _matvec(a, x, out)


# --------------------------------------------------------------------------------------------
# availability


@dataclass
class _Status:
    checked: bool = False
    reason: str = ""
    loops: np.ndarray | None = None
    compile_s: float = 0.0


_STATUS = _Status()
_CHECK_LOCK = threading.Lock()


def check() -> str:
    """Empty string if the compiled loop can run here, else why not (checked once).

    Compiles (or loads from numba's cache) the kernels and compares, bit for bit, NumPy's
    tanh, power, sin and cos called through the kernels with the ufuncs themselves, and the
    kernels' ``np.dot`` with NumPy's ``@`` for 1 to 12 joints.
    """
    if _STATUS.checked:
        return _STATUS.reason
    with _CHECK_LOCK:  # one thread compiles and probes; the others wait for its verdict
        if not _STATUS.checked:
            _STATUS.reason = _check()
            _STATUS.checked = True
    return _STATUS.reason


def _check() -> str:
    """The work of :func:`check`; returns the reason (empty if available)."""
    if _IMPORT_ERROR:
        return _IMPORT_ERROR
    if os.environ.get("FTSMC_PIN_BACKEND", "") == "numpy":
        return "FTSMC_PIN_BACKEND=numpy is set"
    start = time.perf_counter()
    try:
        major = int(np.__version__.split(".")[0])
        if major not in (1, 2):
            raise RuntimeError(f"NumPy {np.__version__}: the ufunc layout is known for 1.x, 2.x")
        loops = _loop_addresses()
        rng = np.random.default_rng(12345)
        for n in (1, 2, 3, 7, 8, 9, 16):
            for _ in range(32):
                x = rng.standard_normal(n) * np.exp(rng.uniform(-12.0, 3.0, n))
                y = rng.uniform(0.05, 3.5, n)
                out = np.empty(n)
                for slot, ufunc in ((_TANH, np.tanh), (_SIN, np.sin), (_COS, np.cos)):
                    probe_unary(loops[slot], loops[slot + 1], x, out)
                    if not np.array_equal(out, ufunc(x)):
                        raise RuntimeError(f"np.{ufunc.__name__} through its loop differs")
                ax = np.abs(x)
                probe_binary(loops[_POW], loops[_POW + 1], ax, y, out)
                if not np.array_equal(out, ax**y):
                    raise RuntimeError("np.power through its loop differs")
                for a in (y[0], 2.0, 0.5, 1.0, -1.0, 0.0):  # x ** a for a Python float a
                    probe_scalar_power(loops[_POW], loops[_POW + 1], ax, np.array([a]), out)
                    if not np.array_equal(out, ax ** float(a)):
                        raise RuntimeError(f"x ** {a} through NumPy's power loop differs")

        shapes = [(n, n) for n in range(1, 13)] + [(m, k) for m in (1, 2, 3, 7) for k in
                                                  (1, 2, 3, 4, 5, 8, 13, 20)]  # fmt: skip
        for m, k in shapes:  # square: mass matrices; (nv, K): the sinusoids' amplitudes
            for _ in range(20):
                a = rng.standard_normal((m, k))
                x = rng.standard_normal(k)
                out = np.empty(m)
                probe_dot(a, x, out)
                if not np.array_equal(out, a @ x):
                    raise RuntimeError(f"the kernels' a @ x differs from NumPy's for {m}×{k}")
                if m == k and not probe_vdot(x) == x.dot(x) == x @ x:  # norm(q), v @ v
                    raise RuntimeError(f"the kernels' x·x differs from NumPy's for {k} joints")
        _warm_up(loops)
        _STATUS.loops = loops
    except Exception as error:  # any failure only disables the compiled loop
        return f"compiled loop disabled: {error}"
    finally:
        _STATUS.compile_s = time.perf_counter() - start
    return ""


def compile_seconds() -> float:
    """Wall time of :func:`check` (compilation, or loading numba's cache, plus the probes)."""
    check()
    return _STATUS.compile_s


def _int_vector(loops, nv, nq, n, substeps, simple_q, simple_v, cont_q, cont_v) -> np.ndarray:
    """The int64 array ``iv`` of every kernel: loop addresses, sizes, joint index arrays."""
    sizes = [len(simple_q), len(cont_q), nv, nq, n, substeps, 0, 0, 0]  # addresses: later
    parts = [loops, sizes, simple_q, simple_v, cont_q, cont_v]
    return np.concatenate([np.asarray(x, dtype=np.int64) for x in parts])


def _warm_up(loops: np.ndarray) -> None:
    """Compile (or load) the kernels for the array types the loop passes."""
    nv, nq, n = 2, 4, 1
    fb, w, _, _, _ = buffer(nv, nq)
    w[NU1] = 1.0
    iv = _int_vector(loops, nv, nq, n, 1, [], [], [0, 2], [0, 1])
    tab = np.zeros((n + 1, TD + 3, nv))
    log = np.zeros((13, n + 1, nv))
    eye = np.eye(nv)
    vec = np.zeros(nv)
    iv[_FB], iv[_TAB], iv[_LOG] = fb.ctypes.data, tab.ctypes.data, log.ctypes.data
    measure(0, iv)
    control(0, eye, vec, eye, iv)
    control_noisy(0, eye, vec, eye, eye, vec, eye, iv)
    boukattaya(0, eye, vec, eye, iv)
    boukattaya_noisy(0, eye, vec, eye, eye, vec, eye, iv)
    for j in (1, 2, 3, 4):
        stage(j, 0, 0, vec, iv)
    tab2 = np.zeros((1, 3, nv))
    terms = np.zeros(1)
    a = np.zeros((nv, 1))
    sinusoid_rows(np.zeros(1), terms, terms, a, vec, a, a, tab2, 0, 1, 2, loops)


# --------------------------------------------------------------------------------------------
# the loop


def _overridden(obj) -> list[str]:
    """Methods of ``obj``'s class replaced on the instance (the compiled loop would not call
    them)."""
    cls = type(obj)
    return sorted(
        name
        for name, value in vars(obj).items()
        if callable(value) and callable(getattr(cls, name, None))
    )


def why_not(plant, model, controller, options, reference=None, disturbance=None) -> str:
    """Empty string if this run can use the compiled loop, else the reason it cannot.

    The compiled loop runs the library's own classes only (exact types, no method replaced on
    an instance), since it does not call their methods: it repeats their arithmetic. It also
    tabulates the reference and τ_d before the loop, so they must be the library's (pure
    functions of t): a trajectory of :mod:`ftsmc_pin.reference`, and a ``Sinusoids`` or no τ_d.
    """
    from .controllers.boukattaya import Boukattaya
    from .controllers.ftsmc import FTSMC
    from .observer import FVECDO
    from .reference import Sinusoids, Trajectory
    from .robot import PerturbedRobot, Robot

    if type(plant) is not PerturbedRobot or type(model) is not Robot:
        return "the compiled loop needs a PerturbedRobot plant and a Robot model"
    if type(controller) not in (FTSMC, Boukattaya):
        return (
            "the compiled loop runs the FTSMC and Boukattaya et al.'s controller only, not "
            f"{type(controller).__name__}"
        )
    if type(controller) is FTSMC:
        if type(controller.observer) is not FVECDO:
            return "the compiled loop runs the FTSMC with its own FVECDO only"
        if controller.observer.acceleration != "finite_difference":
            return "the compiled loop runs the finite-difference observer only"
    objects = [("plant", plant), ("model", model), ("controller", controller)]
    if type(controller) is FTSMC:
        objects.append(("observer", controller.observer))
    if reference is not None:
        if not (
            isinstance(reference, Trajectory)
            and type(reference).__module__ == Trajectory.__module__
        ):
            return (
                f"the compiled loop tabulates the library's references only, not "
                f"{type(reference).__name__} (a user class may not be a pure function of t)"
            )
        objects.append(("reference", reference))
    if disturbance is not None and not getattr(disturbance, "is_zero", False):
        if type(disturbance) is not Sinusoids:
            return (
                f"the compiled loop tabulates a Sinusoids τ_d only, not "
                f"{type(disturbance).__name__} (a user class may not be a pure function of t)"
            )
        objects.append(("disturbance", disturbance))
    for what, obj in objects:
        replaced = _overridden(obj)
        if replaced:
            return f"the compiled loop would not call the {what}'s replaced {', '.join(replaced)}"
    if options.accelerometer:
        return "the compiled loop has no accelerometer"
    if options.input_gain_floor is not None:
        return "the compiled loop does not record Assumption 1 (input_gain_floor)"
    if plant.nv != model.nv:
        return "plant and model have different numbers of joints"
    for name in ("_simple_q", "_simple_v", "_cont_q", "_cont_v"):
        if not np.array_equal(getattr(plant, name), getattr(model, name)):
            return "plant and model have different joint coordinates"
    if plant.model.nq != model.model.nq:
        return "plant and model have different configuration sizes"
    reason = check()
    if reason:
        return reason
    nv = plant.nv
    shapes = {(nv, nv)}  # mass matrices; then the sinusoids' amplitude matrices
    shapes |= {(nv, x._omega.size) for x in (reference, disturbance) if type(x) is Sinusoids}
    return _products_agree(shapes)


_AGREED: set[tuple[int, int]] = set()


def _products_agree(shapes) -> str:
    """Empty string if the kernels' ``a @ x`` (and ``x·x`` for square ``a``) equal NumPy's
    for matrices of these (rows, columns), on random probes (once per shape)."""
    rng = np.random.default_rng(777)
    for m, k in sorted(set(shapes) - _AGREED):
        if k == 0:
            continue
        for _ in range(16):
            a = rng.standard_normal((m, k))
            x = rng.standard_normal(k)
            out = np.empty(m)
            probe_dot(a, x, out)
            if not np.array_equal(out, a @ x):
                return f"compiled loop disabled: its {m}×{k} matrix-vector product differs"
            if m == k and not probe_vdot(x) == x.dot(x) == x @ x:
                return f"compiled loop disabled: its {k}-vector dot product differs"
        _AGREED.add((m, k))
    return ""


def _sinusoid_arrays(sinusoids) -> tuple[np.ndarray, ...]:
    """Writable copies (the same bits) of a Sinusoids' ω, φ, A_q, c, A_v, A_a."""
    r = sinusoids
    return tuple(x.copy() for x in (r._omega, r._phase, r._a_q, r.offset, r._a_v, r._a_a))


def _tables(
    reference,
    tau_d_signal,
    n: int,
    dt: float,
    h: float,
    substeps: int,
    nv: int,
    loops: np.ndarray,
    noise: tuple[FloatArray, FloatArray] | None,
) -> np.ndarray:
    """(n + 1, rows, nv): y_des, ẏ_des, ÿ_des at t_k, the noise, τ_d at the RK4 times."""
    from .reference import Sinusoids

    tab = np.zeros((n + 1, TD + 3 * substeps, nv))
    times = np.arange(n + 1) * dt  # k·dt as the loop computes it
    if type(reference) is Sinusoids and not reference._omega.size:  # constant: A @ [] = 0
        tab[:, QDES] = np.zeros(nv) + reference.offset
        tab[:, VDES] = np.zeros(nv)
        tab[:, ADES] = np.zeros(nv)
    elif type(reference) is Sinusoids:
        r = reference
        sinusoid_rows(times, *_sinusoid_arrays(r), tab, QDES, VDES, ADES, loops)
    else:
        for k in range(n + 1):
            ref = reference.sample(k * dt)
            tab[k, QDES], tab[k, VDES], tab[k, ADES] = ref.q, ref.v, ref.a
    if noise is not None:
        tab[:, NOISEQ], tab[:, NOISEV] = noise
    half = 0.5 * h
    cols = []
    for i in range(substeps):
        ti = times + i * h
        cols += [(TD + i, ti), (TD + substeps + i, ti + half), (TD + 2 * substeps + i, ti + h)]
    if type(tau_d_signal) is Sinusoids and not tau_d_signal._omega.size:  # constant
        for col, _ in cols:
            tab[:, col] = np.zeros(nv) + tau_d_signal.offset
    elif type(tau_d_signal) is Sinusoids:
        s = tau_d_signal
        for col, ts in cols:
            sinusoid_rows(ts, *_sinusoid_arrays(s), tab, col, -1, -1, loops)
    elif not getattr(tau_d_signal, "is_zero", False):  # why_not refuses other signals
        raise RuntimeError(f"fastloop: cannot tabulate τ_d of type {type(tau_d_signal).__name__}")
    return tab


def _setup_ftsmc(controller, w: np.ndarray, sc: np.ndarray) -> None:
    """The FTSMC's and the FVECDO's gains into the workspace."""
    params = controller.sliding_params
    g = controller.gains
    c = controller._constants()
    og = controller.observer.gains
    for row, value in (
        (THETA1G, g.theta1), (THETA2G, g.theta2), (OMEGA, g.omega), (NU1, g.nu1),
        (ALPHA4, g.alpha4), (ALPHA5, g.alpha5), (ALPHA6STAR, g.alpha6_star), (P2, g.p2),
        (LAMBDA2, g.lambda2), (MU2, g.mu2), (C1, g.c1), (C2, g.c2), (C3, g.c3), (C4, g.c4),
        (ETA, g.eta), (THETA1OMEGA, c.theta1_omega), (OMEGAM1, c.omega_minus_1),
        (THETA2NU1, c.theta2_nu1), (ONEPC1, c.one_plus_c1), (L1, og.l1), (L2, og.l2),
        (L3, og.l3), (ALPHA1, og.alpha1), (ALPHA2, og.alpha2), (ALPHA3, og.alpha3),
        (P1, og.p1), (LAMBDA1, og.lambda1), (MU1, og.mu1), (UPSILON, og.upsilon),
        (LIN, controller.observer._lin),
    ):  # fmt: skip
        w[row] = np.broadcast_to(np.asarray(value, dtype=float), (w.shape[1],))
    w[THETA1HAT0] = controller.observer._theta1_hat0
    sc[DT] = controller.observer.dt
    sc[TOBS] = controller.t_obs
    if params.high_degree_limit is not None:
        sc[F_HDL], sc[HDL] = 1.0, float(params.high_degree_limit)
    sc[F_EQ22] = float(params.reaching_law == "eq22")
    sc[F_SMOOTH] = float(bool(params.smooth_sign))


def _setup_boukattaya(controller, w: np.ndarray, sc: np.ndarray) -> None:
    """Boukattaya et al.'s gains, and the products its update forms, into the workspace."""
    p = controller.params
    w[BHAT0], w[BHAT1], w[BHAT2] = controller._b_hat
    w[DHAT] = w[THETA1TILDE] = np.nan  # it has no observer: these signals stay NaN
    sc[B_ALPHA], sc[B_BETA], sc[B_B1], sc[B_B2] = p.alpha, p.beta, p.b1, p.b2
    sc[B_2MB], sc[B_AM1], sc[B_BM1] = 2.0 - p.beta, p.alpha - 1.0, p.beta - 1.0
    sc[B_B1A], sc[B_B2B], sc[B_K], sc[B_XI] = p.b1 * p.alpha, p.b2 * p.beta, p.k, p.xi
    sc[B_BL] = p.boundary_layer
    dt = controller.dt
    sc[B_DTL0], sc[B_DTL1], sc[B_DTL2] = dt * p.lambda0, dt * p.lambda1, dt * p.lambda2


def run(
    plant,
    model,
    controller,
    reference,
    tau_d_signal,
    q: FloatArray,
    v: FloatArray,
    options,
    limit: FloatArray | None,
    log_block: np.ndarray,
    progress: Callable[[int, int], None] | None,
) -> tuple[int, str, str] | None:
    """The compiled loop; fills ``log_block`` (13, n + 1, nv) and returns (last, status,
    message) as the NumPy loop would, or None if the NumPy loop must re-run it."""
    from .controllers.ftsmc import FTSMC

    loops = _STATUS.loops
    nv = plant.nv
    n = options.n_steps
    dt = options.dt
    substeps = int(options.substeps)
    h = dt / substeps
    nq = plant.model.nq
    fb, w, mat, cfg, sc = buffer(nv, nq)
    w[Q], w[V] = q, v
    w[VISC] = plant.viscous_friction
    w[COUL] = plant.coulomb_friction
    if limit is not None:
        w[LIMIT] = limit
    sc[H], sc[HALF], sc[SIXTH], sc[SIMDT] = h, 0.5 * h, h / 6.0, dt
    sc[EPS], sc[BLOWUP] = plant.coulomb_smoothing, options.blowup
    sc[F_FRICTION] = float(plant._has_friction)
    sc[F_LIMIT] = float(limit is not None)
    noisy = options.noise_q > 0 or options.noise_v > 0
    sc[F_NOISY] = float(noisy)
    if type(controller) is FTSMC:
        _setup_ftsmc(controller, w, sc)
        kernel, kernel_noisy = control, control_noisy
    else:
        _setup_boukattaya(controller, w, sc)
        kernel, kernel_noisy = boukattaya, boukattaya_noisy
    iv = _int_vector(
        loops, nv, nq, n, substeps,
        plant._simple_q, plant._simple_v, plant._cont_q, plant._cont_v,
    )  # fmt: skip
    noise = None
    if noisy:  # the draws of rng.normal(0, σ_q, nv), rng.normal(0, σ_v, nv) at every step
        z = np.random.default_rng(options.seed).standard_normal((n + 1, 2, nv))
        noise = (0.0 + options.noise_q * z[:, 0], 0.0 + options.noise_v * z[:, 1])
    try:
        tab = _tables(reference, tau_d_signal, n, dt, h, substeps, nv, loops, noise)
    except KeyboardInterrupt:  # before the first period, as the NumPy loop would report it
        return -1, "interrupted", "interrupted by the user at t = 0.0000 s"
    except Exception:  # e.g. a reference that raises: the NumPy loop raises it where it should
        return None
    log = log_block

    import pinocchio as pin

    aba, crba, nle = pin.aba, pin.crba, pin.nonLinearEffects
    decompose, minv = pin.cholesky.decompose, pin.cholesky.computeMinv
    pm, pd, nm, nd = plant.model, plant.data, model.model, model.data
    pn, pt, ps, vs, uf, vm, vt = cfg[PN], cfg[PT], cfg[PS], w[VS], w[UF], w[VM], w[V]
    progress_every = options.progress_every
    status, message, last = "completed", "", -1
    # The kernels find the buffers through their addresses in iv (fewer arguments to pass);
    # fb, tab and log stay referenced here until the loop ends.
    iv[_FB], iv[_TAB], iv[_LOG] = fb.ctypes.data, tab.ctypes.data, log.ctypes.data
    layout_ok = (
        tab.shape == (n + 1, TD + 3 * substeps, nv)
        and log.shape == (len(LOGGED), n + 1, nv)
        and log.dtype == np.float64
        and all(x.flags.c_contiguous for x in (fb, tab, log))
    )
    if not layout_ok:  # the kernels rebuild these arrays from their addresses and shapes
        raise RuntimeError("fastloop: unexpected buffer layout")
    measure(0, iv)
    updated = False  # the controller's state lives in w from the first update on
    try:
        for k in range(n + 1):
            m = crba(nm, nd, pn)
            b = nle(nm, nd, pn, vm)
            decompose(nm, nd)
            mi = minv(nm, nd)
            if noisy:  # the logger's terms at the true state
                m_t = crba(nm, nd, pt)
                b_t = nle(nm, nd, pt, vt)
                decompose(nm, nd)
                if kernel_noisy(k, m, b, mi, m_t, b_t, minv(nm, nd), iv):
                    return None
            elif kernel(k, m, b, mi, iv):
                return None
            updated = True
            code = stage(1, k, 0, aba(pm, pd, ps, vs, uf), iv)
            last = k
            if code:
                if code == DIVERGED:
                    status = "diverged"
                    message = f"non-finite torque or acceleration at t = {k * dt:.4f} s"
                break  # DIVERGED or DONE
            if substeps == 1:
                stage(2, k, 0, aba(pm, pd, ps, vs, uf), iv)
                stage(3, k, 0, aba(pm, pd, ps, vs, uf), iv)
                code = stage(4, k, 0, aba(pm, pd, ps, vs, uf), iv)
            else:
                for i in range(substeps):
                    if i:
                        stage(1, k, i, aba(pm, pd, ps, vs, uf), iv)
                    stage(2, k, i, aba(pm, pd, ps, vs, uf), iv)
                    stage(3, k, i, aba(pm, pd, ps, vs, uf), iv)
                    code = stage(4, k, i, aba(pm, pd, ps, vs, uf), iv)
                    if code:
                        break
            if code:
                if code == REPLAY:
                    return None
                qa, va = w[Q], w[V]  # BLOWN_UP
                status = "diverged"
                message = (
                    f"blow-up after t = {k * dt:.4f} s: |state| exceeded {options.blowup:g} "
                    f"(max |q| = {np.max(np.abs(qa)):.3g} rad, max |v| = "
                    f"{np.max(np.abs(va)):.3g} rad/s)"
                )
                break
            if progress is not None and k % progress_every == 0:
                progress(k, n)
    except KeyboardInterrupt:
        status = "interrupted"
        message = f"interrupted by the user at t = {(last + 1) * dt:.4f} s"
    finally:  # also when an exception leaves (e.g. raised by the progress callback)
        if updated:
            _write_back(controller, w, mat)
    return last, status, message


def _write_back(controller, w: np.ndarray, mat: np.ndarray) -> None:
    """Leave the controller in the state its own updates would have left it."""
    from .controllers.ftsmc import FTSMC

    if type(controller) is not FTSMC:  # Boukattaya et al.
        controller._b_hat[:] = w[BHAT0 : BHAT2 + 1]
        controller.signals.s[:] = w[S]
        return
    obs = controller.observer
    obs._started = True
    obs.xi2_hat = w[XI2HAT].copy()
    obs.theta1 = w[THETA1].copy()
    obs.theta1_hat = w[THETA1HAT].copy()
    obs.theta1_tilde = w[THETA1TILDE].copy()
    obs.d_hat = w[DHAT].copy()
    obs._xi2_prev = w[XI2PREV].copy()
    obs._drift_prev = w[DRIFTPREV].copy()
    obs._h_prev = mat[HPREV].copy()
    controller._t0 = 0.0 if controller._t0 is None else controller._t0
    controller.alpha6 = w[ALPHA6].copy()
    controller.u_a = w[UA].copy()
    controller.u_b = w[UB].copy()
    controller.signals.s = w[S].copy()
    controller.signals.d_hat = w[DHAT].copy()
    controller.signals.obs_error = w[THETA1TILDE].copy()


__all__ = ["check", "compile_seconds", "run", "why_not"]
