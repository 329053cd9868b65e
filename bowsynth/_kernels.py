"""numba kernels of the bowsynth engine: friction laws, the ``exact`` delay model
and the ``rom`` reduced order model, sample loops without Python objects.

All kernels are ``@njit(cache=CACHE, _nrt=False)`` (``CACHE``: see _jit) without
``fastmath`` (NaN checks must survive).  Without numba's reference-counting runtime no array
can be allocated inside a kernel (scratch arrays come from the caller), and
passing arrays between kernels costs no atomic reference counts, which took
40 % of the exact model's time.  Every jitted function of the engine lives
in this module, because numba's cache does not notice changes in functions
of other files (the reference solvers and the benchmark baseline keep their
own).  Module globals read by kernels are true constants only (numba freezes
them at compile time); everything that can change is passed as an argument.

Conventions shared with :mod:`bowsynth.engine`:

* friction laws: 0 = Coulomb, 1 = hyperbolic, 2 = exponential;
* branches: 0 = stick, 1 = slip+ (h > 0), -1 = slip- (h < 0), 2 = no contact
  (before the first sample, or the bow lifted: mu = 0);
* event kinds: 0 = "stick" (slip -> stick), 1 = "slip" (stick -> slip),
  2 = "jump" (slip -> slip of the other sign);
* control rows (``ctrl[k, n]`` holds the value for the step that starts at
  sample n): see ``C_*`` below;
* failure codes returned by ``exact_process`` and ``rom_process`` instead of
  an event count: ``ERR_*`` below (engine.Voice turns each into its error).
"""
import math

from numba import njit, uint64

from ._jit import CACHE

# control rows
C_V0, C_MU, C_XI, C_DT, C_BETA, C_RATIO, C_VC, N_CTRL = 0, 1, 2, 3, 4, 5, 6, 7

LAW_COULOMB, LAW_HYPERBOLIC, LAW_EXPONENTIAL = 0, 1, 2
BRANCH_FREE = 2
EV_STICK, EV_SLIP, EV_JUMP = 0, 1, 2

# failure codes (negative return values of the process kernels)
ERR_SHORT_DELAY = -1    # exact: a delay line shorter than 4 samples
ERR_EVENTS = -2         # more switches than the event buffer holds (8 per sample)
ERR_NONFINITE = -3      # the state became non-finite
ERR_TENSION = -4        # exact: the Kirchhoff-Carrier tension made a delay line too short
ERR_WORK = -5           # exact: the tension shortens the lines so fast that the loss filters
                        # are refitted nearly every sample (unbounded work)
ERR_SUBSTEP = -6        # rom: more than ROM_MAX_EVENTS switches inside one substep
ERR_KNOTS = -7          # rom: more switches in one sample than the harmonic modes' knots hold
ERR_FOLD = -8           # rom: more than ROM_MAX_FOLD_STEPS steps in the slip velocity in a substep

# reconstruction of the delay-line signal between cell averages
RECON_CONSTANT, RECON_PPM = 0, 1

# exact model: integer state slots
(XI_N, XI_BRANCH, XI_KB, XI_KN, XI_KO, XI_MB, XI_MN, XI_MO, XI_RECON, XI_NBOXB, XI_NBOXN,
 XI_REACHB, XI_REACHN, XI_WORK, XI_PEND, XI_GRANT, XI_FNEXT, XI_FFIX,
 XI_LAG, XI_FRONT, XI_JHEAD, XI_JTAIL, XI_HWB, XI_HWN, XI_SPEC, XI_JNEWB, XI_JNEWN,
 XI_LEN) = range(28)
# (XI_HWB, XI_HWN: the highest cell of the bridge and nut lines a step has needed; cells
#  filtered beyond it were filtered ahead, XI_SPEC = 1 allows that: exact_prepare)
# (XI_WORK: operations spent in the loss fits (passivity grids, least squares), summed; see exact_tension)
# (XI_PEND, XI_GRANT, XI_FNEXT, XI_FFIX: the fit table and the refit budget, see loss_update)
# (XI_LAG, XI_FRONT, XI_JHEAD, XI_JTAIL: the band-limited bridge output, see bridge_output)
# (XI_JNEWB, XI_JNEWN: the newest cell of the bridge and nut lines a jump was offered to
#  mark_jump in, recorded or not, so no recorded jump is newer: filtered_upto skips
#  jump_corrections for cells no recorded jump can reach)
# exact model: float state slots
# (XF_LBETA, XF_LXI, XF_LDT: beta, xi and dt of the last loss-filter fit)
# (XF_C: wave speed sqrt(T) of the Kirchhoff-Carrier string; XF_PB, XF_PN, XF_PO: its read positions)
# (XF_DEBT: work of the refits forced by a shrinking delay, leaking REFIT_DEBT_DECAY per sample)
(XF_LAM, XF_T, XF_D, XF_DB, XF_DN, XF_DO, XF_HSTAR, XF_GMIN, XF_LBETA, XF_LXI, XF_LDT,
 XF_C, XF_PB, XF_PN, XF_PO, XF_DEBT, XF_PREV) = range(17)
XF_LEN = XF_PREV + N_CTRL
# rows of the exact model's line buffer: outgoing cells, filtered cells, running sums
# (L_SIG: the Kirchhoff-Carrier string's travel clock at each sample boundary)
# (L_JX + q, L_TX + q: the jump the step wrote into cell k of line q (0 bridge, 1 nut), its
# size and its position in the cell, 0 for none: mark_jump; L_JY + q, L_TY + q: the jump
# the filtered cell k of line q (2: the bridge output) holds, for its reconstruction)
L_XB, L_XN, L_YB, L_YN, L_YO, L_SB, L_SN, L_SIG = 0, 1, 2, 3, 4, 5, 6, 7
L_JX, L_TX, L_JY, L_TY = 8, 10, 12, 15
L_ROWS = 18
A_SHARP = 0.3   # samples: a line whose Poisson half-width is below this passes written jumps sharp
LINE_TOL = 1e-12       # a breakpoint this near theta is at theta (line_at reads it on the side
                       # asked for; line_jumps_at and the step's breakpoints match to it)
PIECE_MIN = 3e-12      # a step's pieces this short are skipped: on a longer one the three points
                       # w is read at (its ends and its middle) are each more than LINE_TOL from
                       # the other breakpoints, so each is read on the piece's side of every jump

# rows of the taps array: bridge, nut, bridge output core taps; box radii and heights of
# line q (0 bridge, 1 nut) in rows T_BOXR + 2 q and T_BOXH + 2 q; T_A: line q's constants for
# its written jumps in columns TJ * q + (TJ_A: the Poisson half-width a in samples, 0 without
# damping; TJ_S: the core's DC gain; TJ_LAM, TJ_RHO: the Poisson part's scale and
# normalisation; TJ_P: its DC gain; TJ_FR, TJ_P1R: psi_core's constants) and in rows
# T_CH + q, T_CP + q the core's and the Poisson part's cumulative taps (jump_constants)
T_BOXR, T_BOXH, T_A, T_CH, T_CP, T_ROWS = 3, 4, 7, 8, 11, 14
TJ, TJ_A, TJ_S, TJ_LAM, TJ_RHO, TJ_P, TJ_FR, TJ_P1R = 8, 0, 1, 2, 3, 4, 5, 6
BOX_RATIO = 1.4    # radius ratio of successive boxes of the loss kernel's staircase
FIT_RING = 1.0 / 48.0   # time: ring width of the lines' staircases (fit_line_gains)
MAX_BOXES = 64
T_CORE = 0.25      # time: longest core of the loss kernel (taps), the rest is boxes
A_TINY = 1e-15     # samples: a loss kernel narrower than this is the identity (it differs from
                   # it by ~A_TINY; below ~3e-17 1 - exp(-a pi) rounds to 0 and the Poisson
                   # formulas lose every digit)
# work of the loss refits forced by a shrinking delay (exact_tension), in units of 2^20
# operations (~3 ms): what the loss fits spent (XI_WORK: least squares, passivity grids); at most
# REFIT_DEBT_MAX units in a burst and REFIT_DEBT_DECAY per sample sustained, else ERR_WORK
REFIT_UNIT = float(1 << 20)
REFIT_DEBT_MAX = 256.0
REFIT_DEBT_DECAY = 1.0 / 256

# the bridge-force output (``bridge`` of exact_process): none, the point value of the
# reconstruction, or band-limited (BLEP/BLAMP at every jump and kink, see bridge_output)
BRIDGE_OFF, BRIDGE_POINT, BRIDGE_BLEP = 0, 1, 2
BLEP_W = 8           # samples: half-width of the band-limiting kernel (the output's least lag)
BLEP_FC = 0.42       # cycles per sample: its cutoff (the -6 dB point)
BLEP_KAISER = 6.0    # its Kaiser window's beta
BLEP_P = 64          # table nodes per sample (cubic Hermite between them, error < 2e-9)
BLEP_RING = 128      # cells of the rings (a power of two above lag + W + 4)
BLEP_MAX_LAG = 64    # samples: the longest lag the rings serve
# rows of an exact voice's ``cells``: 0-5 the cached reconstructions of the two lines and the
# bridge line's frontier, 6-7 the bridge line at the lagged output point, 8 scratch, then the
# rings: columns 0-2 the sub-cell jumps (position, jump, kink) in order, columns 4-6 the jump,
# kink and bend at each cell's left boundary (row CELL_RING + cell % BLEP_RING)
CELL_RING = 9
CELL_ROWS = CELL_RING + BLEP_RING
N_CIDX = 4


def _blep_tables():
    """Nodes of the band-limited step H(u) = int_{-W}^u h (h: a Kaiser-windowed sinc with
    cutoff BLEP_FC, unit area, support |u| < BLEP_W samples), of h = H', of the
    band-limited ramp Q(u) = int_{-W}^u H, and of the band-limited half parabola's residual
    int_{-W}^u Q - u_+^2 / 2 (made 0 at u = W) and its derivative, BLEP_P per sample.  The
    integrals are Simpson's rule on a grid 16x finer."""
    import numpy as np

    def kernel(u):
        w = np.i0(BLEP_KAISER * np.sqrt(np.maximum(0.0, 1.0 - (u / BLEP_W) ** 2)))
        return 2.0 * BLEP_FC * np.sinc(2.0 * BLEP_FC * u) * w / np.i0(BLEP_KAISER)

    def cumulative_simpson(y, du):           # on every other node
        return np.concatenate(([0.0], np.cumsum(du / 3.0 * (y[0:-2:2] + 4.0 * y[1:-1:2] + y[2::2]))))

    fine = 16
    n = 2 * BLEP_W * BLEP_P * fine
    u = np.linspace(-BLEP_W, BLEP_W, n + 1)
    h = kernel(u)
    H = cumulative_simpson(h, u[1] - u[0])            # at u[::2]
    h = h / H[-1]
    H = H / H[-1]
    H = 0.5 * (H + 1.0 - H[::-1])                      # exactly antisymmetric about 1/2
    Q = cumulative_simpson(H, 2.0 * (u[1] - u[0]))     # at u[::4]; Q(W) = W by the symmetry
    S = cumulative_simpson(Q, 4.0 * (u[1] - u[0]))     # at u[::8]
    k = slice(None, None, fine)
    up = np.maximum(u[k], 0.0)
    H, h, Q, S = H[::fine // 2], h[k], Q[::fine // 4], S[::fine // 8]
    c = S[-1] - 0.5 * BLEP_W ** 2          # the kernel's second moment / 2
    # rows: H and its derivative h (the step), Q (the ramp; its derivative is row 0), the
    # half parabola's residual and its derivative
    return np.stack((H, h, Q, S - 0.5 * up ** 2 - c * H, Q - up - c * h))


BLEP_TAB = _blep_tables()


def _blep_taps():
    """BLEP_TAB rearranged per tap: [row, q, j] at u = q / BLEP_P + W - 1 - j (q = 0..P,
    j = 0..2W-1), the sharp step, ramp and half parabola subtracted (taps j < W lie at
    u >= 0, the others at u <= 0: one-sided at u = 0).  Rows: the step's residual and its
    derivative, the ramp's residual (its derivative is row 0), the half parabola's residual
    and its derivative."""
    import numpy as np
    q = np.arange(BLEP_P + 1)[:, None]
    j = np.arange(2 * BLEP_W)[None, :]
    k = q + (2 * BLEP_W - 1 - j) * BLEP_P
    u = q / BLEP_P + BLEP_W - 1 - j
    step = (j < BLEP_W).astype(float)
    H, h, Q, S, dS = (BLEP_TAB[r][k] for r in range(5))
    return np.stack((H - step, h, Q - u * step, S, dS))


BLEP_TAPS = _blep_taps()

GAUSS3_X = (0.1127016653792583, 0.5, 0.8872983346207417)
GAUSS3_W = (0.2777777777777778, 0.4444444444444444, 0.2777777777777778)


@njit(cache=CACHE, _nrt=False, inline="always")
def controls_changed(ctrl, s, xf, prev):
    """True when a control other than v0 differs at sample s from the values in xf[prev:]."""
    for k in range(1, N_CTRL):
        if ctrl[k, s] != xf[prev + k]:
            return True
    return False


# ---------------------------------------------------------------------------
# friction laws (DESIGN.md section 3): lambda = sign(h) phi(|h|) in slip
# ---------------------------------------------------------------------------
@njit(cache=CACHE, _nrt=False)
def fr_phi(h, law, r, vc):
    """phi(h) for h >= 0: 1 (Coulomb), r + (1-r) vc/(vc+h), r + (1-r) exp(-h/vc)."""
    if law == LAW_HYPERBOLIC:
        return r + (1.0 - r) * vc / (vc + h)
    if law == LAW_EXPONENTIAL:
        return r + (1.0 - r) * math.exp(-h / vc)
    return 1.0


@njit(cache=CACHE, _nrt=False)
def fr_dphi(h, law, r, vc):
    """phi'(h) for h >= 0."""
    if law == LAW_HYPERBOLIC:
        return -(1.0 - r) * vc / ((vc + h) * (vc + h))
    if law == LAW_EXPONENTIAL:
        return -(1.0 - r) / vc * math.exp(-h / vc)
    return 0.0


@njit(cache=CACHE, _nrt=False)
def fr_fold(d, law, r, vc):
    """Fold of the slip+ branch of the load line: (h*, g_min).

    g(h) = h + d phi(h) is the relative velocity w = v0 - v_h that puts the
    contact at slip velocity h.  Where 1 + d phi'(h) < 0 near h = 0, g first
    falls: its minimum g_min at h* is the fold where the slip branch ends.
    Without a fold (h* = 0) g_min = g(0) = d.
    """
    hs = 0.0
    if law == LAW_HYPERBOLIC:
        k = d * (1.0 - r) * vc
        if k > vc * vc:
            hs = math.sqrt(k) - vc
    elif law == LAW_EXPONENTIAL:
        k = d * (1.0 - r) / vc
        if k > 1.0:
            hs = vc * math.log(k)
    return hs, hs + d * fr_phi(hs, law, r, vc)


@njit(cache=CACHE, _nrt=False)
def fr_branch_floor(d, law, r, vc):
    """Lowest slip velocity the slip+ branch's root may take: the fold h* where there is one;
    without a fold the branch ends at h = 0 and its root is continued smoothly below 0, down
    to where g(h) = h + d phi(h) stops increasing (at most vc/2 (hyperbolic) or vc
    (exponential) below 0).  A Runge-Kutta stage that evaluates the branch a little past its
    end then sees a smooth right-hand side instead of the kink of a clamp at 0."""
    hs, gm = fr_fold(d, law, r, vc)
    if hs > 0.0 or law == LAW_COULOMB:
        return hs
    k = d * (1.0 - r) * vc if law == LAW_HYPERBOLIC else d * (1.0 - r) / vc
    if law == LAW_HYPERBOLIC:
        return max(math.sqrt(k) - vc, -0.5 * vc)
    return max(vc * math.log(k), -vc) if k > 0.0 else -vc


# rom: slip near a fold is integrated in the slip velocity where the branch's slope
# 1 + d phi'(h) in the load-line coordinate is below ROM_FOLD_ZONE (rom_fold_advance)
ROM_FOLD_ZONE = 0.5
ROM_FOLD_TIME = 0.05        # ... and the fold is less than this far ahead in time
ROM_MAX_FOLD_STEPS = 4096   # steps in the slip velocity within one substep


@njit(cache=CACHE, _nrt=False)
def fr_zone_edge(d, law, r, vc, hs):
    """The load-line value w = g(x) at the edge of a fold's zone, where the branch's slope
    1 + d phi'(x) equals ROM_FOLD_ZONE (x > h*); g_min = g(h*) without a fold."""
    if hs <= 0.0:
        return hs + d * fr_phi(hs, law, r, vc)
    if law == LAW_HYPERBOLIC:
        x = math.sqrt(d * (1.0 - r) * vc / (1.0 - ROM_FOLD_ZONE)) - vc
    else:
        x = vc * math.log(d * (1.0 - r) / (vc * (1.0 - ROM_FOLD_ZONE)))
    return x + d * fr_phi(x, law, r, vc)


@njit(cache=CACHE, _nrt=False, inline="always")
def fr_slip_root(w, d, law, r, vc, hs):
    """Stable slip velocity h > hs with h + d phi(h) = w (hs: the fold h*, or a lower floor
    for a branch continued past its end, fr_branch_floor; w below the branch gives hs).
    Closed forms inline (Coulomb, hyperbolic); the exponential law's Newton iteration is
    the call fr_slip_root_exponential."""
    if law == LAW_COULOMB:
        return max(w - d, 0.0)
    if law == LAW_HYPERBOLIC:
        # (h + vc)(h + d r - w) + d (1 - r) vc = 0: larger root, cancellation-free
        b = vc + d * r - w
        c = vc * (d - w)
        disc = b * b - 4.0 * c
        if disc < 0.0:
            disc = 0.0
        s = math.sqrt(disc)
        if b <= 0.0:
            h = 0.5 * (s - b)
        else:
            h = -2.0 * c / (b + s)
        return max(h, hs)
    return fr_slip_root_exponential(w, d, r, vc, hs)


@njit(cache=CACHE, _nrt=False)
def fr_slip_root_exponential(w, d, r, vc, hs):
    """fr_slip_root for the exponential law: safeguarded Newton on g(h) - w, increasing
    for h > h*."""
    law = LAW_EXPONENTIAL
    lo = hs
    hi = max(w - d * r, hs) + 1e-300
    h = max(w - d * r, hs)
    for _ in range(100):
        g = h + d * fr_phi(h, law, r, vc) - w
        if g > 0.0:
            hi = h
        else:
            lo = h
        dg = 1.0 + d * fr_dphi(h, law, r, vc)
        hn = h - g / dg if dg > 0.0 else 0.5 * (lo + hi)
        if not (lo <= hn <= hi):
            hn = 0.5 * (lo + hi)
        if abs(hn - h) <= 1e-16 * max(1.0, abs(h)):
            h = hn
            break
        h = hn
    return h


@njit(cache=CACHE, _nrt=False, inline="always")
def fr_lambda(w, d, law, r, vc, hs, branch):
    """Friction lambda on a branch for the load-line value w (h = w - d lambda)."""
    if branch == 0:
        return w / d
    sg = 1.0 if branch == 1 else -1.0                # one inlined root for both slip branches
    return sg * fr_phi(fr_slip_root(sg * w, d, law, r, vc, hs), law, r, vc)


@njit(cache=CACHE, _nrt=False)
def fr_resolve(w, d, gmin, branch):
    """McIntyre-Woodhouse rule: the branch that holds at w, given the current one.

    Stay on the current branch while it exists (stick: |w| <= d; slip+:
    w >= g_min; slip-: w <= -g_min); when it ends, jump along the load line to
    the solution met first in the direction of the jump.  From rest (branch 2)
    the first solution met when lambda grows from 0 is taken.
    """
    if branch == 0:
        if w > d:
            return 1
        if w < -d:
            return -1
        return 0
    if branch == 1:
        if w >= gmin:
            return 1
        if w >= -d:
            return 0
        return -1
    if branch == -1:
        if w <= -gmin:
            return -1
        if w <= d:
            return 0
        return 1
    if w >= gmin:
        return 1
    if w <= -gmin:
        return -1
    return 0


# ---------------------------------------------------------------------------
# exact (delay) model: finite-volume waveguide
# ---------------------------------------------------------------------------
@njit(cache=CACHE, _nrt=False)
def poisson_taps(a, m, theta1, out):
    """Loss taps: band-limited Poisson kernel of half-width ``a`` samples on |j| <= m.

    The string's modal damping (every mode with damping ratio beta) makes a
    travelling component of temporal angular frequency w lose exp(-a |w|) on
    a path of time-length tau, a = beta tau / sqrt(1-beta^2) (time units):
    convolution with the Poisson kernel.  Its band-limited samples are
    (1/pi) a (1 - (-1)^j e^{-a pi}) / (a^2 + j^2); truncated to |j| <= m and
    scaled so the gain at the fundamental theta1 (rad/sample) is exact.
    """
    if a <= 0.0 or m == 0:
        out[0] = 1.0
        for j in range(1, 2 * m + 1):
            out[j] = 0.0
        if m > 0:
            out[m] = 1.0
            out[0] = 0.0
        return
    e = math.exp(-a * math.pi)
    gain = 0.0
    for j in range(-m, m + 1):
        sgn = -1.0 if (j % 2) != 0 else 1.0
        h = a * (1.0 - sgn * e) / (math.pi * (a * a + j * j))
        out[j + m] = h
        gain += h * math.cos(theta1 * j)
    scale = math.exp(-a * theta1) / gain
    for j in range(2 * m + 1):
        out[j] *= scale


@njit(cache=CACHE, _nrt=False, inline="always")
def ring_ix(i, mask):
    """Index i of a ring of mask + 1 cells, unsigned: numba then skips the negative-index
    wraparound it adds for a signed index (three instructions per read of a line)."""
    return uint64(i & mask)


SR_RATIO = 8.0   # jump / side variation above which a cell is read as holding a jump


@njit(cache=CACHE, _nrt=False, inline="always")
def recon_cell(buf, row, i, mask):
    """Reconstruction of cell i: (kind, p0, p1, p2, q0, q1, theta).

    kind 0, a parabola P(u) = p0 + u (p1 + p2 (1 - u)) on 0 <= u <= 1: the
    piecewise-parabolic method of Colella & Woodward (1984) with their
    monotonicity limiter (fourth-order interface values on smooth signals,
    no overshoot at jumps).

    kind 1, a jump inside the cell (Harten's subcell resolution): when cell i
    lies monotonically between neighbours whose difference is SR_RATIO times
    larger than the variation on either side, the signal is the linear
    extrapolation of the left cells, p0 + p1 u, for u < theta and of the right
    cells, q0 + q1 u, for u >= theta, with the jump position theta chosen so
    the cell average is exact (p2 = 0 here; a recorded jump's cell adds a curvature
    p2 u (1 - u) to both sides).  A jump at a sub-sample time thus survives
    transport without smearing (exact for isolated jumps in piecewise-linear
    signals); the mean over the cell is the cell average in both kinds.

    In a filtered line (rows L_YB .. L_YO), a jump recorded where it was written (mark_jump,
    kept sharp by jump_corrections) is not searched for: within two cells of one, the
    jumps' cell means are taken out, the rest is reconstructed as above (Harten's test still
    finds the jumps nobody recorded: a written state's), and the jumps are put back where
    they are (kind 1 in the jump's own cell: the rest's parabola on both sides, its
    curvature p2 u (1 - u) shared by them, plus the jump: recon_marked).  Harten's test
    misses most of the jumps the bow writes: the slip that follows a release makes their
    sides steep.
    """
    if L_YB <= row <= L_YO:
        jrow = L_JY + row - L_YB
        for c in range(i - 2, i + 3):
            if buf[jrow, ring_ix(c, mask)] != 0.0:
                return recon_marked(buf, row, i, mask)
    return cell_shape(buf[row, ring_ix(i - 2, mask)], buf[row, ring_ix(i - 1, mask)],
                      buf[row, ring_ix(i, mask)], buf[row, ring_ix(i + 1, mask)],
                      buf[row, ring_ix(i + 2, mask)])


@njit(cache=CACHE, _nrt=False)
def recon_marked(buf, row, i, mask):
    """recon_cell of cell i of a filtered row with recorded jumps within two cells (a call,
    not inlined: it is rare, and every inlined copy costs compile time)."""
    am2 = buf[row, ring_ix(i - 2, mask)]
    am1 = buf[row, ring_ix(i - 1, mask)]
    a0 = buf[row, ring_ix(i, mask)]
    a1 = buf[row, ring_ix(i + 1, mask)]
    a2 = buf[row, ring_ix(i + 2, mask)]
    jrow = L_JY + row - L_YB
    trow = L_TY + row - L_YB
    off = 0.0
    jin = 0.0
    tin = 0.0
    for c in range(i - 2, i + 3):
        J = buf[jrow, ring_ix(c, mask)]
        if J == 0.0:
            continue
        # the recorded jumps' cell means taken out, the rest reconstructed, the jumps
        # put back where they are
        t = buf[trow, ring_ix(c, mask)]
        am2 -= jump_mean(J, t, c, i - 2)
        am1 -= jump_mean(J, t, c, i - 1)
        a0 -= jump_mean(J, t, c, i)
        a1 -= jump_mean(J, t, c, i + 1)
        a2 -= jump_mean(J, t, c, i + 2)
        if c < i:
            off += J
        elif c == i:
            jin = J
            tin = t
    if jin != 0.0:
        # the jump's cell: the rest's parabola on both sides (kind 1 with the shared
        # curvature p2 u (1 - u)), the jump added after it
        _k, p0, p1, p2, _q0, _q1, _t = ppm_cell(am2, am1, a0, a1, a2)
        return 1, p0 + off, p1, p2, p0 + off + jin, p1, tin
    k, p0, p1, p2, q0, q1, th = cell_shape(am2, am1, a0, a1, a2)
    return k, p0 + off, p1, p2, q0 + off if k == 1 else q0, q1, th


@njit(cache=CACHE, _nrt=False, inline="always")
def cell_shape(am2, am1, a0, a1, a2):
    """recon_cell's reconstruction of cell a0 from its five cells (Harten's jump or PPM)."""
    jump = a1 - am1
    if (a0 - am1) * (a1 - a0) > 0.0 and abs(jump) > SR_RATIO * (abs(am1 - am2) + abs(a2 - a1)):
        sl = am1 - am2
        sr = a2 - a1
        l0 = am1 + 0.5 * sl          # L(u) = am1 + sl (u + 1/2)
        r0 = a1 - 1.5 * sr           # R(u) = a1 + sr (u - 3/2)
        # int_0^th L + int_th^1 R = a0: quadratic A th^2 + B th + C = 0
        A = 0.5 * (sl - sr)
        B = l0 - r0
        C = r0 + 0.5 * sr - a0
        th = -1.0
        if A == 0.0:
            if B != 0.0:
                th = -C / B
        else:
            disc = B * B - 4.0 * A * C
            if disc >= 0.0:
                sq = math.sqrt(disc)
                q = -0.5 * (B + sq) if B >= 0.0 else -0.5 * (B - sq)
                t1 = q / A
                t2 = C / q if q != 0.0 else t1
                th = t1 if 0.0 <= t1 <= 1.0 else t2
        if 0.0 <= th <= 1.0:
            return 1, l0, sl, 0.0, r0, sr, th
    return ppm_cell(am2, am1, a0, a1, a2)


@njit(cache=CACHE, _nrt=False, inline="always")
def jump_mean(J, t, c, j):
    """Mean over cell j of a jump J at position t of cell c."""
    return J if j > c else (J * (1.0 - t) if j == c else 0.0)


@njit(cache=CACHE, _nrt=False, inline="always")
def ppm_cell(am2, am1, a0, a1, a2):
    """The limited PPM parabola of cell a0 (recon_cell's kind 0) from its five cells."""
    vl = (-am2 + 7.0 * am1 + 7.0 * a0 - a1) * (1.0 / 12.0)     # (products, not divisions:
    vr = (-am1 + 7.0 * a0 + 7.0 * a1 - a2) * (1.0 / 12.0)     # they are on the step's path)
    vl = min(max(vl, min(am1, a0)), max(am1, a0))
    vr = min(max(vr, min(a0, a1)), max(a0, a1))
    if (vr - a0) * (a0 - vl) <= 0.0:
        return 0, a0, 0.0, 0.0, 0.0, 0.0, 0.0
    dv = vr - vl
    mid = a0 - 0.5 * (vl + vr)
    lim = dv * dv * (1.0 / 6.0)
    if dv * mid > lim:
        vl = 3.0 * a0 - 2.0 * vr
    elif -lim > dv * mid:
        vr = 3.0 * a0 - 2.0 * vl
    dv = vr - vl
    return 0, vl, dv, 6.0 * a0 - 3.0 * (vl + vr), 0.0, 0.0, 0.0


@njit(cache=CACHE, _nrt=False, inline="always")
def cell_value(kind, p0, p1, p2, q0, q1, th, u):
    if kind == 0:
        return p0 + u * (p1 + p2 * (1.0 - u))
    if u < th:
        return p0 + u * (p1 + p2 * (1.0 - u))
    return q0 + u * (q1 + p2 * (1.0 - u))


@njit(cache=CACHE, _nrt=False, inline="always")
def cell_integral(kind, p0, p1, p2, q0, q1, th, a, b):
    """Integral of the cell reconstruction from u = a to u = b (0 <= a <= b <= 1)."""
    if kind == 0:
        return p0 * (b - a) + 0.5 * (p1 + p2) * (b * b - a * a) - p2 * (b * b * b - a * a * a) * (1.0 / 3.0)
    acc = p2 * (0.5 * (b * b - a * a) - (b * b * b - a * a * a) * (1.0 / 3.0))
    if a < th:
        e = min(b, th)
        acc += p0 * (e - a) + 0.5 * p1 * (e * e - a * a)
    if b > th:
        e = max(a, th)
        acc += q0 * (b - e) + 0.5 * q1 * (b * b - e * e)
    return acc


@njit(cache=CACHE, _nrt=False, inline="always")
def recon_value(buf, row, p, mask):
    """Point value of the reconstructed signal at position p."""
    f0 = math.floor(p)
    k, a, b, c, d, e, t = recon_cell(buf, row, int(f0), mask)
    return cell_value(k, a, b, c, d, e, t, p - f0)


@njit(cache=CACHE, _nrt=False)
def first_crossing(w0, w1, c, thr, lo, up):
    """First theta in (lo, 1] where w(theta) = w0 + theta (w1 - w0) + c theta (1 - theta)
    crosses thr upwards (up = True) or downwards; 2.0 when it does not.

    The dense output of a step is this parabola (it matches both end values
    and the exact step mean); its roots are solved in closed form without
    cancellation, so a switch is located to rounding error.
    """
    # g(theta) = A theta^2 + B theta + C
    A = -c
    B = (w1 - w0) + c
    C = w0 - thr
    best = 2.0
    if A == 0.0:
        if B != 0.0:
            r = -C / B
            if lo < r <= 1.0 and ((B > 0.0) == up):
                best = r
        return best
    disc = B * B - 4.0 * A * C
    if disc <= 0.0:
        return best
    s = math.sqrt(disc)
    q = -0.5 * (B + s) if B >= 0.0 else -0.5 * (B - s)
    r1 = q / A
    r2 = C / q if q != 0.0 else r1
    for r in (r1, r2):
        if lo < r <= 1.0:
            slope = 2.0 * A * r + B
            if slope != 0.0 and ((slope > 0.0) == up) and r < best:
                best = r
    return best


@njit(cache=CACHE, _nrt=False, inline="always")
def filtered_upto(buf, xrow, yrow, taps, trow, m, k_hi, kdone, mask, jnew):
    """Compute the loss-filtered cells y[k] = sum_j h_j x[k - j] for kdone < k <= k_hi, then
    correct them near the jumps written into x (jump_corrections; ``jnew``: the newest cell
    of x a jump may be recorded in, so that cells out of every jump's reach skip the call)."""
    jy = L_JY + yrow - L_YB
    for k in range(kdone + 1, k_hi + 1):
        acc = 0.0
        for j in range(-m, m + 1):
            acc += taps[trow, j + m] * buf[xrow, ring_ix(k - j, mask)]
        buf[yrow, ring_ix(k, mask)] = acc
        buf[jy, ring_ix(k, mask)] = 0.0          # the filtered cell holds no jump yet
    if k_hi > kdone and jnew >= kdone - m:
        jump_corrections(buf, xrow, yrow, taps, trow, m, kdone + 1, k_hi, mask)
    return max(kdone, k_hi)


@njit(cache=CACHE, _nrt=False)
def jump_constants(taps, q, m):
    """Line q's constants for jump_corrections, computed when its taps change: the core's
    DC gain S and cumulative taps (T_CH), and for a kernel wider than A_SHARP the Poisson
    part of its core: the core is h_j = lam P_a^bl(j) - const (the staircase's first level
    subtracted), lam from its centre, the band-limited P_a's cumulative samples (T_CP), their
    sum, rho: that sum over the continuous P_a's mass on |t| < m + 1/2, and psi_core's
    constants for R = m + 1/2."""
    c = TJ * q
    a = taps[T_A, c + TJ_A]
    acc = 0.0
    for j in range(2 * m + 1):
        taps[T_CH + q, j] = acc
        acc += taps[q, j]
    taps[T_A, c + TJ_S] = acc
    for k in (TJ_LAM, TJ_RHO, TJ_P, TJ_FR, TJ_P1R):
        taps[T_A, c + k] = 0.0
    if a >= A_SHARP and m >= 1:
        taps[T_A, c + TJ_LAM] = (taps[q, m] - taps[q, m + 1]) / (poisson_bl(a, 0) - poisson_bl(a, 1))
        acc = 0.0
        for j in range(-m, m + 1):
            taps[T_CP + q, j + m] = acc
            acc += poisson_bl(a, j)
        R = m + 0.5
        fR = math.atan(R / a) / math.pi            # P_a's mass on |t| < R is 2 fR
        taps[T_A, c + TJ_P] = acc
        taps[T_A, c + TJ_RHO] = acc / (2.0 * fR)
        taps[T_A, c + TJ_FR] = fR
        taps[T_A, c + TJ_P1R] = (R * math.atan(R / a) - 0.5 * a * math.log(a * a + R * R)) / math.pi


@njit(cache=CACHE, _nrt=False, inline="always")
def cumulative_weight(taps, row, total, m, dk, th):
    """sum_i w_i h_i over |i| <= m with w_i = 1 for i < dk, 1 - th at i = dk, 0 after: the
    response of taps h (cumulative in ``row``, sum ``total``) to a jump's cell means."""
    if dk > m:
        return total
    if dk < -m:
        return 0.0
    lo = taps[row, dk + m]
    hi = taps[row, dk + m + 1] if dk < m else total
    return lo + (1.0 - th) * (hi - lo)


@njit(cache=CACHE, _nrt=False)
def jump_corrections(buf, xrow, yrow, taps, trow, m, k0, k1, mask):
    """Filter the jumps written into x (mark_jump) as jumps, not as cell means.

    A jump at a sub-sample time written into x as a cell mean and filtered by the core taps
    h_j comes out as sum_j h_j x[k - j]: the cell means of the jump are not band-limited, and
    the taps pass their aliased part at their in-band gain, so the filtered cells depend on
    the jump's sub-sample phase and the reconstruction reads a different shape at every
    phase (`benchmarks/cell_aliasing.py`: -45 .. -40 dB of non-harmonic energy for a pulse
    train, at every half-width of the kernel; this is what made a 1x note less clean than a
    2x one).  Cells k0 .. k1 are corrected for each jump of x within the core's reach:
    the taps' response to the jump's cell means is replaced by the jump's exact cell means
    through the kernel itself (constants: jump_constants):
    * a line whose Poisson half-width a is below A_SHARP samples keeps the jump sharp, with
      the core's DC gain S = sum_j h_j, and records it (size J S, position) in the filtered
      row's jump rows, so that recon_cell reads it where it is;
    * a wider kernel rounds it: the Poisson part of the core (h_j = lam P_a^bl(j) - const)
      acts as the continuous P_a on |t| < m + 1/2, scaled to the taps' own DC, so the
      correction vanishes beyond the core.
    """
    c0 = TJ * trow
    a = taps[T_A, c0 + TJ_A]
    sharp = a < A_SHARP
    S = taps[T_A, c0 + TJ_S]
    q = 1 if xrow == L_XN else 0
    jy = L_JY + yrow - L_YB
    ty = L_TY + yrow - L_YB
    for c in range(max(0, k0 - m - 1), k1 + m + 2):
        J = buf[L_JX + q, ring_ix(c, mask)]
        if J == 0.0:
            continue
        th = buf[L_TX + q, ring_ix(c, mask)]
        tj = c + th
        ka = max(k0, c - m - 1)
        if sharp:
            for k in range(ka, min(k1, c + m + 1) + 1):
                # the taps' response to the jump's cell means (1 - th in cell c, 1 after
                # it) replaced by the sharp jump's
                dk = k - c
                disc = cumulative_weight(taps, T_CH + trow, S, m, dk, th)
                exact = S if dk > 0 else (S * (1.0 - th) if dk == 0 else 0.0)
                if dk == 0:
                    buf[jy, ring_ix(k, mask)] = J * S
                    buf[ty, ring_ix(k, mask)] = th
                buf[yrow, ring_ix(k, mask)] += J * (exact - disc)
            continue
        R = m + 0.5
        lam = taps[T_A, c0 + TJ_LAM]
        rho = taps[T_A, c0 + TJ_RHO]
        sP = taps[T_A, c0 + TJ_P]
        fR = taps[T_A, c0 + TJ_FR]
        p1R = taps[T_A, c0 + TJ_P1R]
        psi_lo = psi_core(ka - tj, a, R, fR, p1R)
        for k in range(ka, min(k1, c + m + 1) + 1):
            # ... by the rounded jump's (psi_core at the cell's two ends, the upper one
            # carried to the next cell)
            dk = k - c
            disc = cumulative_weight(taps, T_CH + trow, S, m, dk, th)
            discp = cumulative_weight(taps, T_CP + trow, sP, m, dk, th)
            psi_hi = psi_core(k + 1 - tj, a, R, fR, p1R)
            exact = disc + lam * (rho * (psi_hi - psi_lo) - discp)
            psi_lo = psi_hi
            buf[yrow, ring_ix(k, mask)] += J * (exact - disc)


@njit(cache=CACHE, _nrt=False)
def psi_core(x, a, R, fR, p1R):
    """int_{-inf}^x of the unit step's response to the Poisson kernel P_a(t) = a / (pi (a^2 +
    t^2)) restricted to |t| < R: the cell means of a rounded jump in closed form (fR =
    atan(R / a) / pi and p1R = (R atan(R / a) - a log(a^2 + R^2) / 2) / pi: jump_constants)."""
    if x <= -R:
        return 0.0
    if x <= R:
        p1x = (x * math.atan(x / a) - 0.5 * a * math.log(a * a + x * x)) / math.pi
        return p1x - p1R + fR * (x + R)
    return 2.0 * R * fR + 2.0 * fR * (x - R)


JUMP_CANCEL = 1e-9   # a recorded jump this small against the jumps it is made of is rounding
JUMP_TINY = 1e-12    # ... or this small against the waves it sits on


@njit(cache=CACHE, _nrt=False)
def mark_jump(buf, xi_, q, n, th, J, tol, mask):
    """Record a jump J of the outgoing wave of line q at theta inside step n if it is larger
    than ``tol`` (jumps at the same theta add up; of two elsewhere in one step the larger is
    kept, the other stays in the cell mean only).  A jump within rounding of zero is none:
    recorded, it would turn its cell's reconstruction from a parabola into two lines by
    chance (recon_cell).  xi_[XI_JNEWB + q] <- n (filtered_upto)."""
    xi_[XI_JNEWB + q] = n
    r = ring_ix(n, mask)
    old = buf[L_JX + q, r]
    if old != 0.0 and abs(buf[L_TX + q, r] - th) < 1e-9:
        s = old + J
        buf[L_JX + q, r] = s if abs(s) > tol + JUMP_CANCEL * abs(old) else 0.0
    elif abs(J) > tol and abs(J) > abs(old):
        buf[L_JX + q, r] = J
        buf[L_TX + q, r] = th


@njit(cache=CACHE, _nrt=False)
def mark_line_jumps(buf, cells, xi_, n, th, dlam, mask):
    """Record the outgoing jumps at a jump of the incoming lines at theta (line_jumps_at): each
    line's outgoing wave is minus the other line's incoming plus d lambda (end_step), so it
    jumps by minus the other line's jump plus ``dlam`` (d times the jump of lambda).  In
    stick the bow reflects an incoming jump whole: the transmitted dlam - (incoming) cancels
    to rounding (JUMP_CANCEL of its parts, JUMP_TINY of the waves), and is not recorded."""
    bl = line_at(cells, 0, th, False)
    br = line_at(cells, 0, th, True)
    nl = line_at(cells, 1, th, False)
    nr = line_at(cells, 1, th, True)
    dmb = br - bl
    dmn = nr - nl
    tol = max(JUMP_CANCEL * (abs(dlam) + abs(dmb) + abs(dmn)),
              JUMP_TINY * (abs(bl) + abs(br) + abs(nl) + abs(nr)))
    mark_jump(buf, xi_, 0, n, th, dlam - dmn, tol, mask)
    mark_jump(buf, xi_, 1, n, th, dlam - dmb, tol, mask)


@njit(cache=CACHE, _nrt=False)
def line_jumps_at(cells, th):
    """Whether a line's reconstruction over the step has a sub-cell jump (kind 1) at theta.

    A jump that arrives at a step's start (theta 0, within LINE_TOL) is passed on there, in
    cell n, and not at the previous step's end, so that it is recorded once.  A difference of
    two cells' values at their boundary is not a jump: in a line without loss PPM's limiter
    leaves such differences beside every large jump (read as jumps, they were recorded and
    reflected by the bow in stick, thousands of them).  A written state records its jumps
    (experiments.write_helmholtz_exact)."""
    for j in range(4):
        if cells[j, 0] == 1 and abs(cells[j, 6] + cells[j, 7] - th) < LINE_TOL:
            return True
    return False


BOX_AHEAD = 64   # cells a line with boxes is filtered ahead of its need (exact_prepare)
BOX_RUN = 8      # cells from which filtered_boxes_upto runs each box over the whole range


@njit(cache=CACHE, _nrt=False, inline="always")
def filtered_boxes_upto(buf, taps, q, m, nbox, k_hi, kdone, mask, jnew):
    """Cells of line q: y[k] = sum_j h_j x[k - j] + sum_b height_b sum_{|i| <= r_b} x[k - i].

    The boxes (running sums of the cumulative row L_SB + q, O(1) each) carry
    the Poisson kernel's long 1/t^2 tail, which the |w| law of the modal
    damping needs at the low harmonics.  From BOX_RUN cells on (and once every box's
    reach lies after cell 0), each box runs over the whole range in contiguous pieces
    of the ring (the compiler vectorises them), adding to the cells in the same order
    as the cell-by-cell loop: the same sums, bit for bit.
    """
    xrow = L_XB + q
    srow = L_SB + q
    rrow = T_BOXR + 2 * q
    hrow = T_BOXH + 2 * q
    k0 = kdone + 1
    nk = k_hi - kdone
    if nk <= 0:
        return kdone
    x = buf[xrow]
    sv = buf[srow]
    y = buf[L_YB + q]
    filtered_upto(buf, xrow, L_YB + q, taps, q, m, k_hi, kdone, mask, jnew)      # the core taps
    if nk >= BOX_RUN and k0 - int(taps[rrow, nbox - 1]) - 1 >= 0:
        size = mask + 1
        for b in range(nbox):
            rr = taps[rrow, b]
            r = int(rr)
            fr = rr - r
            h = taps[hrow, b]
            i = 0
            while i < nk:
                oy = (k0 + i) & mask
                oh = (k0 + i + r + 1) & mask
                ol = (k0 + i - r) & mask
                oe = (k0 + i - r - 1) & mask
                seg = min(nk - i, size - oy, size - oh, size - ol, size - oe)
                ys = y[oy:oy + seg]
                sh = sv[oh:oh + seg]
                sl = sv[ol:ol + seg]
                xh = x[oh:oh + seg]
                xl = x[oe:oe + seg]
                for t in range(seg):
                    ys[t] += h * (sh[t] - sl[t] + fr * (xh[t] + xl[t]))
                i += seg
        return k_hi
    for k in range(k0, k_hi + 1):                  # the boxes cell by cell (cells before 0: none)
        acc = y[ring_ix(k, mask)]
        for b in range(nbox):
            rr = taps[rrow, b]
            r = int(rr)
            fr = rr - r
            lo = k - r
            s_lo = sv[ring_ix(lo, mask)] if lo >= 0 else 0.0
            edge = x[ring_ix(k + r + 1, mask)] + x[ring_ix(k - r - 1, mask)]
            acc += taps[hrow, b] * (sv[ring_ix(k + r + 1, mask)] - s_lo + fr * edge)
        y[ring_ix(k, mask)] = acc
    return k_hi


@njit(cache=CACHE, _nrt=False)
def poisson_bl(a, j):
    """Band-limited Poisson kernel of half-width a (samples) at integer j."""
    sgn = -1.0 if (j % 2) != 0 else 1.0
    return a * (1.0 - sgn * math.exp(-a * math.pi)) / (math.pi * (a * a + j * j))


@njit(cache=CACHE, _nrt=False)
def box_gain(rr, theta):
    """Frequency response of a box of real half-width rr on cells:
    sum_{|i| <= floor(rr)} x[k - i] + frac(rr) (x[k - floor(rr) - 1] + x[k + floor(rr) + 1])."""
    r = int(rr)
    fr = rr - r
    if theta == 0.0:
        return 2.0 * r + 1.0 + 2.0 * fr
    return math.sin((r + 0.5) * theta) / math.sin(0.5 * theta) + 2.0 * fr * math.cos((r + 1) * theta)


@njit(cache=CACHE, _nrt=False)
def poisson_mass(a, t0, t1):
    """Integral of the Poisson kernel (a / pi) / (a^2 + t^2) from t0 to t1."""
    return (math.atan(t1 / a) - math.atan(t0 / a)) / math.pi


@njit(cache=CACHE, _nrt=False)
def line_gain(taps, q, m, nbox, theta):
    """Frequency response of line q's loss filter (core taps and boxes) at theta (rad/sample)."""
    h = 0.0
    for j in range(-m, m + 1):
        h += taps[q, j + m] * math.cos(theta * j)
    for b in range(nbox):
        h += taps[T_BOXH + 2 * q, b] * box_gain(taps[T_BOXR + 2 * q, b], theta)
    return h


@njit(cache=CACHE, _nrt=False)
def kernel_is_passive(taps, q, m, nbox, xi_, work):
    """Whether line q's loss filter (DC gain 1) keeps its gain below 1 at every frequency.

    Each line must be passive by itself: in stick the bow decouples the two
    lines and each is its own loop.  A non-negative kernel is (its gain is at
    most its DC gain).  Otherwise the gain is checked on a grid, 16 points
    per lobe of the widest box up to where the narrowest box has fallen off
    (8 pi / its radius) and 16 per lobe of the core above (a peak between
    grid points is then at most ~0.5 % of the kernel's L1 norm higher; the
    failures this guards against were gains of 1.02 to 13).  The grid is
    evaluated by passive_on_grid (no trigonometric call per tap or box).
    """
    level = 0.0
    positive = True
    for b in range(nbox - 1, -1, -1):
        level += taps[T_BOXH + 2 * q, b]
        positive = positive and level >= 0.0
    for j in range(2 * m + 1):
        positive = positive and taps[q, j] + level >= 0.0
    if positive:
        return True
    rlo = taps[T_BOXR + 2 * q, 0] + 0.5
    rhi = taps[T_BOXR + 2 * q, nbox - 1] + 0.5
    th_hi = min(math.pi, 8.0 * math.pi / rlo)
    n1 = min(8192, int(math.ceil(16.0 * rhi * th_hi / math.pi)) + 8)
    n2 = min(8192, 16 * (m + 1) + 8)
    xi_[XI_WORK] += (n1 + n2) * (2 * m + 1 + nbox)
    return (passive_on_grid(taps, q, m, nbox, 0.0, th_hi / n1, n1, work)
            and passive_on_grid(taps, q, m, nbox, th_hi, (math.pi - th_hi) / n2, n2, work))


PASSIVE_RESEED = 128    # grid points between exact re-seeds of the rotations


@njit(cache=CACHE, _nrt=False)
def box_phases(taps, rrow, nbox, x, s_half, c_half, s_one, c_one):
    """sin and cos of (r + 1/2) x and of (r + 1) x for the boxes of radius r = int(taps[rrow, b])."""
    for b in range(nbox):
        r = int(taps[rrow, b])
        s_half[b] = math.sin((r + 0.5) * x)
        c_half[b] = math.cos((r + 0.5) * x)
        s_one[b] = math.sin((r + 1) * x)
        c_one[b] = math.cos((r + 1) * x)


@njit(cache=CACHE, _nrt=False)
def passive_on_grid(taps, q, m, nbox, th0, h, npts, work):
    """|line_gain| <= 1 + 1e-9 at theta = th0 + i h, i = 1 .. npts.

    The same sum as line_gain, evaluated along a uniform grid: the core by
    Clenshaw's recurrence in cos(theta) (its taps are the coefficients of
    cos(j theta)), each box's sin((r + 1/2) theta) and cos((r + 1) theta) by
    rotating with the grid step, re-seeded with exact values every
    PASSIVE_RESEED points (drift below 1e-13, against a tolerance of 1e-9).
    """
    rrow = T_BOXR + 2 * q
    hrow = T_BOXH + 2 * q
    ss = work[W_PASS]          # sin((r + 1/2) theta) of each box
    sc = work[W_PASS + 1]      # cos((r + 1/2) theta)
    cc = work[W_PASS + 2]      # cos((r + 1) theta)
    cs = work[W_PASS + 3]      # sin((r + 1) theta)
    ra = work[W_PASS + 4]      # rotation by (r + 1/2) h: cos, sin
    rb = work[W_PASS + 5]
    rc = work[W_PASS + 6]      # rotation by (r + 1) h: cos, sin
    rd = work[W_PASS + 7]
    box_phases(taps, rrow, nbox, h, rb, ra, rd, rc)
    for i in range(1, npts + 1):
        th = th0 + i * h
        if (i - 1) % PASSIVE_RESEED == 0:
            box_phases(taps, rrow, nbox, th, ss, sc, cs, cc)
        else:
            for b in range(nbox):
                t1 = ss[b] * ra[b] + sc[b] * rb[b]
                sc[b] = sc[b] * ra[b] - ss[b] * rb[b]
                ss[b] = t1
                t2 = cc[b] * rc[b] - cs[b] * rd[b]
                cs[b] = cs[b] * rc[b] + cc[b] * rd[b]
                cc[b] = t2
        x = math.cos(th)
        b1 = 0.0
        b2 = 0.0
        for j in range(m, 0, -1):
            bj = taps[q, m + j] + taps[q, m - j] + 2.0 * x * b1 - b2
            b2 = b1
            b1 = bj
        g = taps[q, m] + x * b1 - b2
        gs = 0.0
        for b in range(nbox):
            rr = taps[rrow, b]
            gs += taps[hrow, b] * ss[b]
            g += taps[hrow, b] * 2.0 * (rr - int(rr)) * cc[b]
        g += gs / math.sin(0.5 * th)
        if abs(g) > 1.0 + 1e-9:
            return False
    return True


@njit(cache=CACHE, _nrt=False)
def line_loss(a, delay, theta1, target1, dt, mmax, taps, q, xi_, work, ring, rmax):
    """Loss filter of line q (0 bridge, 1 nut): the Poisson kernel of its own path.

    The string's modal damping makes a travelling component of frequency w
    lose exp(-a |w|) on a path (convolution with the Poisson kernel P_a, ``a``
    in samples; see poisson_taps), so each line filters its outgoing wave with
    its own path's kernel and a corner reaching the bow from either side is
    rounded by the path it travelled.  The kernel is core taps (band-limited
    Poisson samples for |t| < t_c = min(4 a, T_CORE)) plus a staircase of
    boxes with real radii out to 0.85 of the line's delay (and at most
    ``rmax`` samples), whose levels are the kernel's mean over each ring (the
    1/t^2 tail that the modal damping's |w| law needs at the low harmonics):
    geometric radii (ratio ~BOX_RATIO) when ``ring`` = 0, else rings of
    width ~``ring`` samples (whose levels fit_line_gains then refits).  t_c and the radii are fixed in time, not in samples, so a finer
    step only samples the same kernel more finely: results converge under step
    refinement.  The gain at DC is made exactly 1 (the Poisson kernel loses
    nothing at w = 0, and each line needs exactly that: the static shape under
    a constant bow force is a pair of DC waves on each side of the bow, and
    any DC loss in one line moves their equilibrium, while a gain above 1
    makes it drift).  With ``target1`` > 0 the gain at the fundamental theta1
    is made ``target1`` as well (a 2x2 solve with the widest box), when that
    keeps the line passive (kernel_is_passive); the staircase itself is
    non-negative and so passive.  Returns the gain at theta1, or -1.0 when
    the delay is too short.
    """
    reach = min(0.85 * delay, math.floor(delay) - 6.0, rmax)   # fixed in time where the delay allows
    r0 = max(min(4.0 * a, T_CORE / dt), 2.5)          # core edge, samples
    mc = min(int(math.floor(r0 - 0.5)), mmax, int(math.floor(delay)) - 4)
    if mc < 0:
        return -1.0
    r0 = max(r0, mc + 0.5)
    rrow = T_BOXR + 2 * q
    hrow = T_BOXH + 2 * q
    nbox = 0
    if reach >= r0 + 2.0:
        if ring > 0.0:
            nbox = min(MAX_BOXES, max(1, int(round((reach - r0) / max(ring, 1.0)))))
        else:
            nbox = min(MAX_BOXES, max(1, int(math.ceil(math.log(reach / r0) / math.log(BOX_RATIO)))))
        prev = r0
        for b in range(1, nbox + 1):
            if ring > 0.0:
                rad = r0 + (reach - r0) * b / nbox
            else:
                rad = r0 * (reach / r0) ** (b / nbox)
            taps[rrow, b - 1] = rad - 0.5        # a box of real half-width rr covers |t| < rr + 1/2
            taps[hrow, b - 1] = poisson_mass(a, prev, rad) / (rad - prev)
            prev = rad
    first = taps[hrow, 0] if nbox > 0 else 0.0
    for b in range(nbox):
        nxt = taps[hrow, b + 1] if b + 1 < nbox else 0.0
        taps[hrow, b] = taps[hrow, b] - nxt          # level differences: box heights
    for j in range(-mc, mc + 1):
        taps[q, j + mc] = poisson_bl(a, j) - first
    h0 = line_gain(taps, q, mc, nbox, 0.0)
    if nbox > 0 and target1 > 0.0:
        # alpha * kernel + delta * widest box: DC gain 1, gain target1 at theta1
        h1 = line_gain(taps, q, mc, nbox, theta1)
        g0 = box_gain(taps[rrow, nbox - 1], 0.0)
        g1 = box_gain(taps[rrow, nbox - 1], theta1)
        det = h0 * g1 - h1 * g0
        alpha = (g1 - target1 * g0) / det
        delta = (h0 * target1 - h1) / det
        if 0.5 < alpha < 2.0:                    # a small correction, or none
            for j in range(2 * mc + 1):
                taps[q, j] *= alpha
            for b in range(nbox):
                taps[hrow, b] *= alpha
            taps[hrow, nbox - 1] += delta
            if kernel_is_passive(taps, q, mc, nbox, xi_, work):
                h0 = 1.0
            else:
                # a short line: the correction would make the gain exceed 1 at some
                # frequency; keep the Poisson staircase (non-negative, DC 1 only)
                taps[hrow, nbox - 1] -= delta
                for j in range(2 * mc + 1):
                    taps[q, j] /= alpha
                for b in range(nbox):
                    taps[hrow, b] /= alpha
    if h0 != 1.0:
        for j in range(2 * mc + 1):
            taps[q, j] /= h0
        for b in range(nbox):
            taps[hrow, b] /= h0
    xi_[XI_MB + q] = mc
    xi_[XI_NBOXB + q] = nbox
    taps[T_A, TJ * q + TJ_A] = a
    xi_[XI_REACHB + q] = int(math.ceil(taps[rrow, nbox - 1])) + 1 if nbox > 0 else mc
    return line_gain(taps, q, mc, nbox, theta1)


N_FIT = 31          # harmonics 0 .. N_FIT - 1 fitted by the long line's staircase
FIT_RIDGES = tuple(10.0 ** (-9.0 + 0.5 * i) for i in range(17))   # ridge weights of the fit
# rows of the exact model's scratch array (shape W_SHAPE): the loss fit's matrices and
# vectors, the step's breakpoints, the band-limiting taps of the current phase (no
# allocation inside the kernels: they run without NRT)
W_LS = N_FIT + 2 * (MAX_BOXES + 1)    # rows of the fit's stacked least-squares system
FIT_KALL = 2048     # harmonics summed in the fit's prior (the ring means of g*)
FIT_SMOOTH = 1e-6   # weight of the fit's penalty on the second differences of the ring levels
W_A = 0
W_M = W_A + N_FIT
W_R, W_WT, W_RHS, W_X, W_X0, W_SC, W_BPS, W_PASS = (W_M + W_LS + k for k in range(8))
# (W_PASS: 8 rows of per-box rotation state for passive_on_grid)
W_BLEP = W_PASS + 8   # the band-limited output's interpolated taps (blep_weights)
BLEP_COL = 2          # their first column (0, 1: valid flag, phase)
W_SHAPE = (W_BLEP + 1, W_LS)
LOSS_REFIT = 1e-2   # relative change of beta, xi, 1 - xi or dt that refits the loss filters


@njit(cache=CACHE, _nrt=False)
def ring_gain(taps, q, b, theta):
    """Gain of ring b of line q's staircase (unit level on rad_{b-1} <= |t| < rad_b)."""
    g = box_gain(taps[T_BOXR + 2 * q, b], theta)
    if b > 0:
        g -= box_gain(taps[T_BOXR + 2 * q, b - 1], theta)
    return g


@njit(cache=CACHE, _nrt=False)
def levels_to_heights(taps, q, x, nb):
    """Box heights of line q from the fit's ring levels x[1 .. nb] (level differences)."""
    for b in range(nb):
        nxt = x[b + 2] if b + 1 < nb else 0.0
        taps[T_BOXH + 2 * q, b] = x[b + 1] - nxt


@njit(cache=CACHE, _nrt=False)
def fit_line_gains(a, aq, theta1, taps, q, alone, xi_, work):
    """Refit line q's core scale and ring levels (docs/engine.md, "The round trip, line by
    line") so that its gains at the harmonics k = 0 .. N_FIT - 1 are exp(-a k theta1) /
    H_other(k): with ``alone`` H_other = 1 and a = aq, line q's own path (the short line,
    as near as its reach allows); else the round trip (a: its Poisson half-width, samples)
    through the other line as it is (the long line, q = 1 for xi < 1/2).

    The short line, truncated at its delay with DC gain 1, cannot follow the |w| law below
    its first resonance (its cusp at w = 0 is cut off).  The long line's rings of width
    FIT_RING reach out to half the fundamental's period (beyond it a kernel only repeats
    what the harmonics see); the exact kernel with the round trip's gains, the periodic
    function g* of the period 2 pi / theta1, is positive everywhere, so the target is
    reachable by a passive line.  Weighted least squares on the gains, each harmonic
    weighted by the inverse of its decay (the residual is the relative error of the decay
    rate; floor 1e-3), toward a prior: the core as line_loss made it and the rings
    at the means of g* (aq continues its gains above N_FIT), so that what the harmonics
    leave free follows the same kernel at every step (results converge under step
    refinement; without it the free directions were rounding noise); fit_attempt.  The
    smallest of FIT_RIDGES that leaves the line passive (kernel_is_passive) is found by
    bisection; then DC exactly 1 (the widest box takes the last ~1e-8).  DC (k = 0) is not
    in the fit, nor is a harmonic at which the other line alone is already as lossy as the
    target.  (Before 2026-12-16 DC was left out by that second test whenever the other line's DC
    gain rounded to at most 1: always in the short line's own fit, in the long line's by the
    last bit; weighting DC in every fit moved the multiple-slip pitch at beta 0.03 by up to
    1.3 cents, and with integer ring edges it was needed: the fit without DC then left DC
    1.3 at beta 0.0005.)  Harmonics
    beyond N_FIT keep what the fit leaves (benchmarks/loss_filter.py).  Returns False when
    no ridge gives a passive filter (the caller then keeps the line's own kernel).
    """
    o = 1 - q
    mb = xi_[XI_MB + o]
    nbb = xi_[XI_NBOXB + o]
    mn = xi_[XI_MB + q]
    nb = xi_[XI_NBOXB + q]
    if nb == 0:
        return True
    nu = nb + 1
    kf = min(N_FIT, int(0.95 * math.pi / theta1) + 1)
    A = work[W_A:W_A + kf, :nu]
    r = work[W_R, :kf]
    wt = work[W_WT, :kf]
    x0 = work[W_X0, :nu]
    sc = work[W_SC, :nu]
    for k in range(kf):
        th = k * theta1
        gb = 1.0 if alone else line_gain(taps, o, mb, nbb, th)
        core = 0.0
        for j in range(-mn, mn + 1):
            core += taps[q, j + mn] * math.cos(th * j)
        A[k, 0] = core
        for b in range(nb):
            A[k, b + 1] = ring_gain(taps, q, b, th)
        target = math.exp(-a * th)
        if k == 0 or abs(gb) <= target:
            # DC: made exactly 1 after the fit (the widest box); else the other line alone is
            # already as lossy as the round trip (its staircase's leakage at a heavily damped
            # high harmonic): no passive gain of line q meets it
            r[k] = 0.0
            wt[k] = 0.0
        else:
            r[k] = target / gb
            wt[k] = 1.0 / max(abs(r[k]) * a * th, 1e-3)
    # the prior: the core as it is, the rings at the means of the periodic kernel g* whose
    # Fourier coefficients are the targets (k < kf; above, line q's own Poisson gains
    # continued from the last fitted harmonic)
    rho = 1.0
    for k in range(kf - 1, 0, -1):
        if wt[k] > 0.0:
            rho = r[k] * math.exp(aq * k * theta1)
            break
    kall = min(int(math.pi / theta1), FIT_KALL)
    xi_[XI_WORK] += (nb + 1) * kall + kf * (2 * mn + 1 + 2 * nb + 2 * (mb + nbb))
    # sum_k c_k sin(k theta1 e) / (k theta1) at every ring edge e, sin(k x) by Chebyshev's
    # recurrence sin((k + 1) x) = 2 cos(x) sin(k x) - sin((k - 1) x) (rows of the passivity
    # grid's scratch, free until the first attempt)
    edge = work[W_PASS, :nb + 1]
    s_prev = work[W_PASS + 1, :nb + 1]
    s_cur = work[W_PASS + 2, :nb + 1]
    twoc = work[W_PASS + 3, :nb + 1]
    acc = work[W_PASS + 4, :nb + 1]
    edge[0] = xi_[XI_MB + q] + 0.5
    for b in range(nb):
        edge[b + 1] = taps[T_BOXR + 2 * q, b] + 0.5
    for i in range(nb + 1):
        x_ = theta1 * edge[i]
        s_prev[i] = 0.0
        s_cur[i] = math.sin(x_)
        twoc[i] = 2.0 * math.cos(x_)
        acc[i] = edge[i]                      # k = 0: c_0 = 1, times e
    for k in range(1, kall + 1):
        ck = r[k] if (k < kf and wt[k] > 0.0) else rho * math.exp(-aq * k * theta1)
        if ck < 1e-13 and k >= kf:
            break
        f = 2.0 * ck / (k * theta1)
        for i in range(nb + 1):
            acc[i] += f * s_cur[i]
            nxt = twoc[i] * s_cur[i] - s_prev[i]
            s_prev[i] = s_cur[i]
            s_cur[i] = nxt
    x0[0] = 1.0
    for b in range(nb):
        x0[b + 1] = (acc[b + 1] - acc[b]) / (edge[b + 1] - edge[b]) * theta1 / (2.0 * math.pi)
    sc[0] = 1.0
    for b in range(nb):
        sc[b + 1] = 1.0 / max(abs(x0[1]), 1e-300)
    work[W_SC, nu] = 1.0                     # the core taps' present scale
    # the smallest ridge of FIT_RIDGES whose fit is passive: the first, else by bisection
    # (passivity comes back as the fit is drawn toward the prior)
    nridge = len(FIT_RIDGES)
    if fit_attempt(FIT_RIDGES[0], A, r, wt, x0, sc, kf, nu, taps, q, mn, nb, xi_, work):
        return True
    if not fit_attempt(FIT_RIDGES[nridge - 1], A, r, wt, x0, sc, kf, nu, taps, q, mn, nb, xi_, work):
        return False
    lo = 0
    hi = nridge - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if fit_attempt(FIT_RIDGES[mid], A, r, wt, x0, sc, kf, nu, taps, q, mn, nb, xi_, work):
            hi = mid
        else:
            lo = mid
    return fit_attempt(FIT_RIDGES[hi], A, r, wt, x0, sc, kf, nu, taps, q, mn, nb, xi_, work)


@njit(cache=CACHE, _nrt=False)
def fit_attempt(ridge, A, r, wt, x0, sc, kf, nu, taps, q, mn, nb, xi_, work):
    """One fit of fit_line_gains at one ridge weight, written into line q's taps; returns
    whether the line is passive.

    min |diag(wt) (A x - r)|^2 + ridge |diag(sc) (x - x0)|^2 + FIT_SMOOTH |sc D2 (x - x0)|^2
    (D2: second differences of the ring levels), as one stacked system solved
    by Householder QR (the normal equations would square its condition).  The core taps
    carry the scale of the previous attempt, kept in work[W_SC, nu] (1 at the first)."""
    nd = max(nu - 3, 0)
    nr = kf + nu + nd
    M = work[W_M:W_M + nr, :nu]
    rhs = work[W_RHS, :nr]
    x = work[W_X, :nu]
    hrow = T_BOXH + 2 * q
    for k in range(kf):
        for j in range(nu):
            M[k, j] = wt[k] * A[k, j]
        rhs[k] = wt[k] * r[k]
    sr = math.sqrt(ridge)
    for i in range(nu):
        for j in range(nu):
            M[kf + i, j] = 0.0
        M[kf + i, i] = sr * sc[i]
        rhs[kf + i] = sr * sc[i] * x0[i]
    # smoothness: the second differences of the levels' departures from the prior (without
    # it the levels take up what the 31 harmonics leave free with an alternating pattern
    # that resonates above the 30th harmonic: gains of 0.09 where the string has 2e-3)
    ss = math.sqrt(FIT_SMOOTH) * sc[1]
    for i in range(nd):
        row = kf + nu + i
        for j in range(nu):
            M[row, j] = 0.0
        M[row, i + 1] = ss
        M[row, i + 2] = -2.0 * ss
        M[row, i + 3] = ss
        rhs[row] = ss * (x0[i + 1] - 2.0 * x0[i + 2] + x0[i + 3])
    lsq_householder(M, rhs, x, nr, nu)
    xi_[XI_WORK] += 2 * nr * nu * nu
    if not x[0] > 0.0:                       # a core of no or negative weight: not a loss kernel
        return False
    levels_to_heights(taps, q, x, nb)
    for j in range(2 * mn + 1):
        taps[q, j] *= x[0] / work[W_SC, nu]
    work[W_SC, nu] = x[0]
    # the DC gain exactly 1 (see line_loss): the widest box takes the last ~1e-8
    h0 = line_gain(taps, q, mn, nb, 0.0)
    taps[hrow, nb - 1] += (1.0 - h0) / box_gain(taps[T_BOXR + 2 * q, nb - 1], 0.0)
    return kernel_is_passive(taps, q, mn, nb, xi_, work)


@njit(cache=CACHE, _nrt=False)
def lsq_householder(M, rhs, x, m, n):
    """x <- argmin |M x - rhs| for the m x n system (m >= n, full column rank) by Householder
    QR; M and rhs are overwritten."""
    for j in range(n):
        norm = 0.0
        for i in range(j, m):
            norm += M[i, j] * M[i, j]
        norm = math.sqrt(norm)
        if norm == 0.0:
            continue
        alpha = -norm if M[j, j] >= 0.0 else norm
        M[j, j] -= alpha                      # v = column - alpha e_j, stored in place
        vv = 0.0
        for i in range(j, m):
            vv += M[i, j] * M[i, j]
        for c in range(j + 1, n):
            d = 0.0
            for i in range(j, m):
                d += M[i, j] * M[i, c]
            f = 2.0 * d / vv
            for i in range(j, m):
                M[i, c] -= f * M[i, j]
        d = 0.0
        for i in range(j, m):
            d += M[i, j] * rhs[i]
        f = 2.0 * d / vv
        for i in range(j, m):
            rhs[i] -= f * M[i, j]
        M[j, j] = alpha                       # R's diagonal
    for i in range(n - 1, -1, -1):
        acc = rhs[i]
        for c in range(i + 1, n):
            acc -= M[i, c] * x[c]
        x[i] = acc / M[i, i]


@njit(cache=CACHE, _nrt=False, inline="always")
def exact_delays(xi, dt):
    """Delays in samples of the bridge line, the nut line and the bridge output (bow ->
    bridge): the paths 2 xi, 2 (1 - xi) and xi at the undamped wave speed 1.

    The string's modal damping (roots -beta |k| +- i |k| w' per wavenumber k, w' =
    sqrt(1 - beta^2)) fixes no single speed for a delay model with zero-phase losses at
    O(beta^2): delays L / w' (the free modes' phase speed w') let a free corner recur at the
    string's period 2 / w', delays L w' (the speed 1 / w' of a wave of real frequency,
    kappa = w (w' - i beta)) put the loop's poles on the string's roots.  The two bracket
    the bowed pitch (0.2..1.2 cents flat and 0.4..1.3 cents sharp of the 800-mode string at
    beta = 0.03), and their geometric mean, the undamped speed, centres it (docs/engine.md,
    "The delays at O(beta^2)").  The losses keep a = beta x delay / w' on every line
    (loss_filters): with any of the three the loop's poles decay at the modal rate beta k pi.
    """
    return 2.0 * xi / dt, 2.0 * (1.0 - xi) / dt, xi / dt


@njit(cache=CACHE, _nrt=False)
def exact_coefs(ctrl, n, law, xf, xi_, taps, mmax, mask, work, ftab, fkey, fint):
    """Derived coefficients of the exact model for the controls of sample n.

    d = mu arccos(beta) / (pi sqrt(1 - beta^2)) (theory.d_pm at Gamma = 0);
    the delays (exact_delays); the loss filters
    (loss_update: the fit table or loss_filters) when loss_refit_needed.  Returns False
    when a delay is too short.
    """
    mu = ctrl[C_MU, n]
    xi = ctrl[C_XI, n]
    dt = ctrl[C_DT, n]
    beta = ctrl[C_BETA, n]
    r = ctrl[C_RATIO, n]
    vc = ctrl[C_VC, n]
    om = math.sqrt(1.0 - beta * beta)
    db, dn, do = exact_delays(xi, dt)
    xf[XF_DB] = db
    xf[XF_DN] = dn
    xf[XF_DO] = do
    if xi_[XI_N] == 0 or mu != xf[XF_PREV + C_MU] or beta != xf[XF_PREV + C_BETA] \
            or r != xf[XF_PREV + C_RATIO] or vc != xf[XF_PREV + C_VC]:
        # the gap and the friction folds (the same numbers again when only xi or dt moved)
        d = mu * math.acos(beta) / (math.pi * om)
        xf[XF_D] = d
        hs, gm = fr_fold(d, law, r, vc)
        xf[XF_HSTAR] = hs
        xf[XF_GMIN] = gm
    if min(math.floor(db), math.floor(dn), math.floor(do)) < 4.0:
        return False
    why = loss_refit_needed(xf, xi_, beta, xi, dt, db, dn, do)
    if why != 0:
        loss_update(why, beta, om, dt, xi, db, dn, do, mmax, taps, xf, xi_, work, ftab, fkey, fint)
    else:
        xi_[XI_PEND] = 0
    recon = RECON_PPM
    if beta == 0.0 and abs(db - round(db)) < 1e-9 and abs(dn - round(dn)) < 1e-9 \
            and abs(do - round(do)) < 1e-9:
        recon = RECON_CONSTANT
    xi_[XI_RECON] = recon
    return True


@njit(cache=CACHE, _nrt=False)
def loss_refit_needed(xf, xi_, beta, xi, dt, db, dn, do):
    """Whether the loss filters must be refitted for these controls.

    The filters depend on beta, xi and dt only through smooth path lengths,
    so a vibrato or a slow bow-position change refits them when one of beta,
    xi, 1 - xi or dt has moved by LOSS_REFIT (relative) since the last fit,
    not every sample (a refit costs 0.1-0.3 ms with the passivity grid; the
    kernels then differ by up to 1 % of their width, the loss per round trip
    by 1 % of itself; delays, d and the friction folds are exact every
    sample).  Returns 0 (no refit), 1 (the controls moved: a refit may wait while
    the current filters still fit the delays, see loss_update), 2 (a delay became too
    short for the current kernel's look-ahead) or 3 (no filters yet, or a change to or
    from beta = 0): 2 and 3 are refitted before the step.
    """
    lb = xf[XF_LBETA]
    ld = xf[XF_LDT]
    if ld == 0.0 or (beta == 0.0) != (lb == 0.0):
        return 3
    if not fit_within(lb, xf[XF_LXI], ld, beta, xi, dt):
        return 1
    if not filters_fit(xi_, db, dn, do):
        return 2
    return 0


@njit(cache=CACHE, _nrt=False, inline="always")
def filters_fit(xi_, db, dn, do):
    """Whether the voice's current loss filters fit the delays (lines_fit)."""
    return lines_fit(xi_[XI_MB], xi_[XI_MN], xi_[XI_MO], xi_[XI_NBOXB], xi_[XI_NBOXN],
                     xi_[XI_REACHB], xi_[XI_REACHN], db, dn, do)


@njit(cache=CACHE, _nrt=False, inline="always")
def lines_fit(mb, mn, mo, nbb, nbn, rb, rn, db, dn, do):
    """Whether the three lines' filters (core taps a side, boxes, reach) fit their delays
    (filter_fits): the bridge, nut and bridge-output lines."""
    return (filter_fits(mb, nbb, rb, db) and filter_fits(mn, nbn, rn, dn)
            and filter_fits(mo, 0, 0, do))


@njit(cache=CACHE, _nrt=False, inline="always")
def fit_within(lb, lx, ld, beta, xi, dt, tol=LOSS_REFIT):
    """Whether a fit made at (lb, lx, ld) serves (beta, xi, dt): each within ``tol``
    (relative; xi relative to min(xi, 1 - xi)) and beta = 0 for both or neither."""
    if (beta == 0.0) != (lb == 0.0):
        return False
    return not (abs(beta - lb) > tol * lb or abs(dt - ld) > tol * ld
                or abs(xi - lx) > tol * min(lx, 1.0 - lx))


@njit(cache=CACHE, _nrt=False, inline="always")
def filter_fits(m, nbox, reach, delay):
    """Whether a line filter (m core taps a side, nbox boxes reaching ``reach``) fits a
    delay: its look-ahead must stay behind the newest written cell."""
    if m > math.floor(delay) - 4.0:
        return False
    return not (nbox > 0 and reach > math.floor(delay) - 5.0)


#: a bank voice whose filters cannot serve the step takes a table entry this far off
#: (relative, as LOSS_REFIT) until its fresh fit is granted
FIT_FALLBACK = 4.0 * LOSS_REFIT
#: fint columns of a fit-table entry: the filters' integer state (xi_ slots)
FIT_INT = (XI_MB, XI_MN, XI_MO, XI_NBOXB, XI_NBOXN, XI_REACHB, XI_REACHN)
N_FIT_INT = 7


@njit(cache=CACHE, _nrt=False)
def fit_copy(taps, xi_, tab, tint, to_table):
    """Copy the loss filters' used taps (core rows to 2 m + 1, box rows to nbox) and
    integer state between a voice (taps, xi_) and a fit-table entry (tab = ftab[e],
    tint = fint[e]): into the entry when ``to_table``, else out of it."""
    for k in range(N_FIT_INT):
        if to_table:
            tint[k] = xi_[FIT_INT[k]]
        else:
            xi_[FIT_INT[k]] = tint[k]
    for q in range(3):
        for j in range(2 * tint[q] + 1):
            if to_table:
                tab[q, j] = taps[q, j]
            else:
                taps[q, j] = tab[q, j]
        for row in (T_CH + q, T_CP + q):
            for j in range(2 * tint[q] + 1):
                if to_table:
                    tab[row, j] = taps[row, j]
                else:
                    taps[row, j] = tab[row, j]
        for j in range(TJ * q, TJ * q + TJ):
            if to_table:
                tab[T_A, j] = taps[T_A, j]
            else:
                taps[T_A, j] = tab[T_A, j]
    for q in range(2):
        for b in range(tint[3 + q]):
            for row in (T_BOXR + 2 * q, T_BOXH + 2 * q):
                if to_table:
                    tab[row, b] = taps[row, b]
                else:
                    taps[row, b] = tab[row, b]


@njit(cache=CACHE, _nrt=False)
def fit_lookup(xf, xi_, beta, xi, dt, db, dn, do, taps, ftab, fkey, fint, tol):
    """Load the nearest fit-table entry that serves these controls within ``tol``
    (fit_within, and each line's filter fits its delay, filter_fits); returns
    whether one did.

    Every entry was made by loss_filters for its own (beta, xi, dt), so it carries
    that fit's guarantees: each line passive, DC gain exactly 1.  The distance is
    the largest of the three relative offsets."""
    best = -1
    bd = 2.0
    for e in range(fkey.shape[0]):
        ld = fkey[e, 2]
        lb = fkey[e, 0]
        lx = fkey[e, 1]
        if ld == 0.0 or not fit_within(lb, lx, ld, beta, xi, dt, tol):
            continue
        fi = fint[e]                          # in FIT_INT order
        if not lines_fit(fi[0], fi[1], fi[2], fi[3], fi[4], fi[5], fi[6], db, dn, do):
            continue
        dist = max(abs(dt - ld) / ld, abs(xi - lx) / min(lx, 1.0 - lx),
                   abs(beta - lb) / lb if lb > 0.0 else 0.0)
        if dist < bd:
            bd = dist
            best = e
    if best < 0:
        return False
    fit_copy(taps, xi_, ftab[best], fint[best], False)
    xf[XF_LBETA] = fkey[best, 0]
    xf[XF_LXI] = fkey[best, 1]
    xf[XF_LDT] = fkey[best, 2]
    return True


@njit(cache=CACHE, _nrt=False)
def fit_store(taps, xi_, beta, xi, dt, ftab, fkey, fint):
    """Keep the voice's current fit (made at beta, xi, dt) in the table's next free or
    oldest replaceable slot (slots below xi_[XI_FFIX] are the fixed, pre-fitted ones)."""
    ns = fkey.shape[0]
    first = xi_[XI_FFIX]
    if ns <= first:
        return
    e = xi_[XI_FNEXT]
    if e < first or e >= ns:
        e = first
    fit_copy(taps, xi_, ftab[e], fint[e], True)
    fkey[e, 0] = beta
    fkey[e, 1] = xi
    fkey[e, 2] = dt
    xi_[XI_FNEXT] = e + 1 if e + 1 < ns else first


@njit(cache=CACHE, _nrt=False)
def loss_update(why, beta, om, dt, xi, db, dn, do, mmax, taps, xf, xi_, work, ftab, fkey, fint):
    """The loss filters for new controls (why = loss_refit_needed(...) != 0): from the
    fit table when an entry serves them, else a fresh fit when one is allowed.

    An entry within LOSS_REFIT that fits the delays (fit_lookup) is loaded, a copy of
    ~50 numbers.  Otherwise a fresh fit (loss_filters, 0.1-0.3 ms) needs a grant:
    xi_[XI_GRANT] < 0 is unlimited (a lone Voice: refit at once, as before the table
    existed), 1 is one fit (given per window by exact_process_bank's budget), 0 none.
    Without a grant a voice whose filters only drifted out of tolerance (why = 1)
    keeps them (they lag the controls), and one whose filters cannot serve the step
    (why = 2, 3) takes the nearest entry within FIT_FALLBACK that does; either is then
    pending (XI_PEND = 1) and looks again, or fits, when the bank allows (XI_PEND = 2,
    once per window; exact_process then re-evaluates even under constant controls).
    Only a voice with no usable entry at all is fitted at once.  Returns True when a
    fresh fit was made (it is stored in the table, fit_store).
    """
    for q in range(2):                      # cells filtered ahead with the filters of before
        if xi_[XI_NBOXB + q] > 0:           # (only lines with boxes are filtered ahead)
            xi_[XI_KB + q] = min(xi_[XI_KB + q], xi_[XI_HWB + q])
    budget = xi_[XI_GRANT] == 0
    wait = why == 1 and budget and filters_fit(xi_, db, dn, do)
    if wait and xi_[XI_PEND] == 1:
        return False                        # waiting for a grant: keep the lagging filters
    if fkey.shape[0] > 0:
        if fit_lookup(xf, xi_, beta, xi, dt, db, dn, do, taps, ftab, fkey, fint, LOSS_REFIT):
            xi_[XI_PEND] = 0
            return False
        if budget and not wait and fit_lookup(xf, xi_, beta, xi, dt, db, dn, do, taps, ftab, fkey,
                                              fint, FIT_FALLBACK):
            xi_[XI_PEND] = 1                # a usable entry within FIT_FALLBACK until a grant
            return False
    if wait:
        xi_[XI_PEND] = 1
        return False
    loss_filters(beta, om, dt, db, dn, do, mmax, taps, xi_, work)
    xf[XF_LBETA] = beta
    xf[XF_LXI] = xi
    xf[XF_LDT] = dt
    if why == 1 and xi_[XI_GRANT] > 0:
        xi_[XI_GRANT] = 0
    xi_[XI_PEND] = 0
    fit_store(taps, xi_, beta, xi, dt, ftab, fkey, fint)
    return True


@njit(cache=CACHE, _nrt=False)
def truncated_loss(beta, om, dt, delay, mmax, theta1, taps, q, xi_):
    """Line q's loss as the Poisson kernel truncated to |j| <= ~6a (poisson_taps): the
    bridge-output read, and the lines without damping (then the identity)."""
    a = beta * delay / om
    m = 0
    if a > A_TINY:
        m = min(mmax, int(math.ceil(6.0 * a)), max(1, int(T_CORE / dt)), int(math.floor(delay)) - 4)
    poisson_taps(a, m, theta1, taps[q])
    taps[T_A, TJ * q + TJ_A] = a if a > A_TINY else 0.0
    xi_[XI_MB + q] = m


@njit(cache=CACHE, _nrt=False)
def loss_filters(beta, om, dt, db, dn, do, mmax, taps, xi_, work):
    """Fit the loss filters of the bridge, nut and bridge-output lines (delays in samples).

    Each line gets its own path's Poisson kernel (line_loss; half-width
    beta * path / w'^2, in samples beta * delay / w') on uniform rings; the shorter line's
    is then fitted to its own path's gains as near as its reach allows, and the longer
    line's (the nut line for xi < 1/2) to the round trip's, exact at the harmonics up to the
    30th (fit_line_gains).  Without damping, or with kernels narrower than A_TINY samples,
    every filter is the identity.
    """
    theta1 = math.pi * om * dt
    truncated_loss(beta, om, dt, do, mmax, theta1, taps, 2, xi_)     # bridge output
    ok = False
    aB = beta * db / om
    aN = beta * dn / om
    if min(aB, aN) > A_TINY:
        half = math.pi / theta1                  # half the fundamental's period, samples
        q = 1 if dn >= db else 0                 # the longer line takes the round trip
        ring = FIT_RING / dt
        hB = line_loss(aB, db, theta1, -1.0, dt, mmax, taps, 0, xi_, work, ring, half if q == 0 else db)
        hN = line_loss(aN, dn, theta1, -1.0, dt, mmax, taps, 1, xi_, work, ring, half if q == 1 else dn)
        ok = hB != -1.0 and hN != -1.0
        if ok:
            # the short line: its own path's gains, as near as its reach allows
            o = 1 - q
            ao = aB if o == 0 else aN
            if not fit_line_gains(ao, ao, theta1, taps, o, True, xi_, work):
                line_loss(ao, db if o == 0 else dn, theta1, -1.0, dt, mmax, taps, o, xi_, work, ring,
                          db if o == 0 else dn)
            # the long line: the round trip
            aq = aN if q == 1 else aB
            if not fit_line_gains(aB + aN, aq, theta1, taps, q, False, xi_, work):
                # no passive fit: line q's own kernel, the fundamental made exact if it can be
                hS = line_gain(taps, o, xi_[XI_MB + o], xi_[XI_NBOXB + o], theta1)
                line_loss(aq, dn if q == 1 else db, theta1, math.exp(-(aB + aN) * theta1) / hS, dt, mmax,
                          taps, q, xi_, work, 0.0, dn if q == 1 else db)
    if not ok:                                   # no damping (identity), or no room for line_loss
        xi_[XI_NBOXB] = 0
        xi_[XI_NBOXN] = 0
        truncated_loss(beta, om, dt, db, mmax, theta1, taps, 0, xi_)
        truncated_loss(beta, om, dt, dn, mmax, theta1, taps, 1, xi_)
        xi_[XI_REACHB] = xi_[XI_MB]
        xi_[XI_REACHN] = xi_[XI_MN]
    for q in range(3):
        jump_constants(taps, q, xi_[XI_MB + q])


@njit(cache=CACHE, _nrt=False)
def fit_table_fill(keys, mmax, taps, xi_, work, ftab, fkey, fint):
    """Pre-fit the first len(keys) entries of a fit table: keys[e] = (beta, xi, dt),
    fitted by loss_filters as exact_coefs would (same delays, bit for bit); ``taps``,
    ``xi_`` and ``work`` are scratch.  Entries whose delays are too short stay empty."""
    for e in range(keys.shape[0]):
        beta = keys[e, 0]
        xi = keys[e, 1]
        dt = keys[e, 2]
        om = math.sqrt(1.0 - beta * beta)
        db, dn, do = exact_delays(xi, dt)
        fkey[e, 2] = 0.0
        if min(math.floor(db), math.floor(dn), math.floor(do)) < 4.0:
            continue
        loss_filters(beta, om, dt, db, dn, do, mmax, taps, xi_, work)
        fit_copy(taps, xi_, ftab[e], fint[e], True)
        fkey[e, 0] = beta
        fkey[e, 1] = xi
        fkey[e, 2] = dt


@njit(cache=CACHE, _nrt=False, inline="always")
def exact_prepare(buf, taps, xi_, q, need, n, mask):
    """Make the loss-filtered cells of line q available up to index ``need``.

    A line with boxes is filtered ahead, up to BOX_AHEAD cells beyond the need where the
    cells it reads are written (xi_[XI_SPEC]; not with the Kirchhoff-Carrier pump, which
    changes written cells): filtered_boxes_upto then runs its boxes over contiguous runs of
    cells.  The filter is what it would be at the step that first needs a cell, because a
    change of the filters (loss_update) drops the cells filtered ahead (XI_HWB: the
    highest cell needed so far); so the output is bit for bit the lazy one's."""
    if q < 2 and xi_[XI_NBOXB + q] > 0:
        m = xi_[XI_MB + q]
        reach = max(xi_[XI_REACHB + q], m)
        avail = n - 2 - reach
        lazy = min(need, avail)
        if lazy > xi_[XI_HWB + q]:
            xi_[XI_HWB + q] = lazy
        kd = xi_[XI_KB + q]
        if lazy > kd:
            hi = lazy
            if xi_[XI_SPEC] == 1:
                hi = max(lazy, min(avail, kd + BOX_AHEAD))
            xi_[XI_KB + q] = filtered_boxes_upto(buf, taps, q, m, xi_[XI_NBOXB + q], hi, kd, mask,
                                                 xi_[XI_JNEWB + q])
        return
    xl = 1 if q == 1 else 0               # the x line that feeds line q (2: the bridge output)
    m = xi_[XI_MB + q]
    xi_[XI_KB + q] = filtered_upto(buf, L_XB + xl, L_YB + q, taps, q, m, min(need, n - 1 - m),
                                   xi_[XI_KB + q], mask, xi_[XI_JNEWB + xl])


@njit(cache=CACHE, _nrt=False, inline="always")
def exact_value(buf, taps, xi_, q, p, n, mask):
    """Loss-filtered outgoing wave of line q (0 bridge, 1 nut, 2 bridge output) at the point p."""
    if xi_[XI_RECON] == RECON_CONSTANT:
        k = int(round(p))
        exact_prepare(buf, taps, xi_, q, k, n, mask)
        return buf[L_YB + q, ring_ix(k, mask)] if k >= 0 else 0.0
    exact_prepare(buf, taps, xi_, q, int(math.floor(p)) + 2, n, mask)
    if p < -4.0:
        return 0.0
    return recon_value(buf, L_YB + q, p, mask)


@njit(cache=CACHE, _nrt=False, inline="always")
def fill_cell(buf, row, i, cells, j):
    """cells[j] <- reconstruction of cell i (kind, 6 coefficients) and its range (lo, hi)."""
    k, a, b, cc, d, e, t = recon_cell(buf, row, i, mask_of(buf))
    cells[j, 0] = k
    cells[j, 1] = a
    cells[j, 2] = b
    cells[j, 3] = cc
    cells[j, 4] = d
    cells[j, 5] = e
    cells[j, 6] = t
    if k == 0:
        lo = min(a, a + b)            # the limited parabola is monotone on the cell
        hi = max(a, a + b)
    else:
        lo, hi = quad_range(a, b, cc, 0.0, t)
        lr, hr = quad_range(d, e, cc, t, 1.0)
        lo = min(lo, lr)
        hi = max(hi, hr)
    cells[j, 8] = lo
    cells[j, 9] = hi


@njit(cache=CACHE, _nrt=False, inline="always")
def quad_range(c0, c1, c2, a, b):
    """(min, max) of c0 + c1 u + c2 u (1 - u) over a <= u <= b (a side of a kind-1 cell)."""
    fa = c0 + a * (c1 + c2 * (1.0 - a))
    fb = c0 + b * (c1 + c2 * (1.0 - b))
    lo = min(fa, fb)
    hi = max(fa, fb)
    if c2 != 0.0:
        v = 0.5 * (c1 + c2) / c2          # the vertex
        if a < v < b:
            fv = c0 + v * (c1 + c2 * (1.0 - v))
            lo = min(lo, fv)
            hi = max(hi, fv)
    return lo, hi


@njit(cache=CACHE, _nrt=False, inline="always")
def mask_of(buf):
    return buf.shape[1] - 1


@njit(cache=CACHE, _nrt=False, inline="always")
def step_line(buf, taps, xi_, q, p0, n, mask, cells, cidx, bps, nbp):
    """Reconstruction of line q over the step [p0, p0 + 1]; returns (mean, nbp).

    ``cells[2*q:2*q+2]`` hold the two cells the step crosses (see fill_cell;
    column 7: theta at which the cell starts); the reconstruction of the
    second is kept for the next step (``cidx[q]`` = index of the first).
    Breakpoints of the step (cell boundary, jumps) are appended to ``bps``.
    """
    f0 = math.floor(p0)
    i = int(f0)
    u0 = p0 - f0
    exact_prepare(buf, taps, xi_, q, i + 3, n, mask)
    row = L_YB + q
    j0 = 2 * q
    if cidx[q] != i:
        if cidx[q] == i - 1:
            for c in range(10):
                cells[j0, c] = cells[j0 + 1, c]
        else:
            fill_cell(buf, row, i, cells, j0)
        fill_cell(buf, row, i + 1, cells, j0 + 1)
        cidx[q] = i
    cells[j0, 7] = -u0
    cells[j0 + 1, 7] = 1.0 - u0
    for j in range(j0, j0 + 2):
        if cells[j, 0] == 1:
            tb = cells[j, 6] + cells[j, 7]
            if 0.0 < tb < 1.0:
                bps[nbp] = tb
                nbp += 1
    if u0 > 0.0:
        bps[nbp] = 1.0 - u0
        nbp += 1
        mean = (cell_integral(cells[j0, 0], cells[j0, 1], cells[j0, 2], cells[j0, 3],
                              cells[j0, 4], cells[j0, 5], cells[j0, 6], u0, 1.0)
                + cell_integral(cells[j0 + 1, 0], cells[j0 + 1, 1], cells[j0 + 1, 2],
                                cells[j0 + 1, 3], cells[j0 + 1, 4], cells[j0 + 1, 5],
                                cells[j0 + 1, 6], 0.0, u0))
    else:
        mean = buf[row, ring_ix(i, mask)]
    return mean, nbp


@njit(cache=CACHE, _nrt=False, inline="always")
def line_range(cells, q, u0):
    """(lo, hi) bound of line q over the step (the range of the cells it touches)."""
    j0 = 2 * q
    if u0 > 0.0:
        return min(cells[j0, 8], cells[j0 + 1, 8]), max(cells[j0, 9], cells[j0 + 1, 9])
    return cells[j0, 8], cells[j0, 9]


@njit(cache=CACHE, _nrt=False)
def line_at(cells, q, th, right):
    """Reconstructed line q at theta inside the step.

    At a breakpoint (a cell boundary or a sub-cell jump) ``right`` selects
    the limit from above; breakpoints are matched to LINE_TOL of the step so
    that rounding in theta cannot pick the wrong side of a jump (hence PIECE_MIN).
    """
    tol = LINE_TOL
    start1 = cells[2 * q + 1, 7]
    if right:
        j = 2 * q + 1 if th >= start1 - tol else 2 * q
    else:
        j = 2 * q + 1 if th > start1 + tol else 2 * q
    u = th - cells[j, 7]
    k = cells[j, 0]
    if k == 1:
        t = cells[j, 6]
        bend = cells[j, 3] * u * (1.0 - u)
        if (right and u >= t - tol) or ((not right) and u > t + tol):
            return cells[j, 4] + cells[j, 5] * u + bend
        return cells[j, 1] + cells[j, 2] * u + bend
    u = min(max(u, 0.0), 1.0)
    return cell_value(k, cells[j, 1], cells[j, 2], cells[j, 3], cells[j, 4], cells[j, 5],
                      cells[j, 6], u)


@njit(cache=CACHE, _nrt=False, inline="always")
def bridge_value(buf, taps, xi_, p, n, mask, cells, cidx, slot):
    """The wave arriving at the bridge at the point p (line 2).  Two readers keep their two
    cells' reconstructions: slot 0 (cells[4:6], cidx[2]) at the bridge, slot 1 (cells[6:8],
    cidx[3]) at the lagged point of the band-limited output."""
    if p < -4.0:
        return 0.0
    f0 = math.floor(p)
    i = int(f0)
    j = 4 + 2 * slot
    # the reconstruction of cell i + 1 (cached for the next step) reads cells up to i + 3
    # (the lagged reader reads behind the bridge reader: its cells are ready)
    if slot == 0:
        exact_prepare(buf, taps, xi_, 2, i + 3, n, mask)
    if cidx[2 + slot] != i:
        if cidx[2 + slot] == i - 1:
            for c in range(10):
                cells[j, c] = cells[j + 1, c]
        else:
            fill_cell(buf, L_YO, i, cells, j)
        fill_cell(buf, L_YO, i + 1, cells, j + 1)
        cidx[2 + slot] = i
    return cell_value(cells[j, 0], cells[j, 1], cells[j, 2], cells[j, 3], cells[j, 4], cells[j, 5],
                      cells[j, 6], p - f0)


@njit(cache=CACHE, _nrt=False, inline="always")
def blep_hermite(row, drow, u):
    """BLEP_TAB[row] at u (|u| < BLEP_W samples) by cubic Hermite interpolation, the
    derivative from BLEP_TAB[drow]."""
    x = (u + BLEP_W) * BLEP_P
    k = min(int(x), 2 * BLEP_W * BLEP_P - 1)
    s = x - k
    s2 = s * s
    s3 = s2 * s
    return ((2.0 * s3 - 3.0 * s2 + 1.0) * BLEP_TAB[row, k] + (3.0 * s2 - 2.0 * s3) * BLEP_TAB[row, k + 1]
            + ((s3 - 2.0 * s2 + s) * BLEP_TAB[drow, k] + (s3 - s2) * BLEP_TAB[drow, k + 1]) / BLEP_P)


@njit(cache=CACHE, _nrt=False, inline="always")
def blep_record(cells, xi_, pos, jump, kink):
    """Append a sub-cell jump of the bridge line (position, jumps of the value and of the
    slope per sample) to the voice's ring of them."""
    t = xi_[XI_JTAIL]
    r = CELL_RING + (t & (BLEP_RING - 1))
    cells[r, 0] = pos
    cells[r, 1] = jump
    cells[r, 2] = kink
    xi_[XI_JTAIL] = t + 1
    if t + 1 - xi_[XI_JHEAD] > BLEP_RING:
        xi_[XI_JHEAD] = t + 1 - BLEP_RING


@njit(cache=CACHE, _nrt=False, inline="always")
def cell_ends(cells, j):
    """(value, slope) at the left end and at the right end of the cell reconstruction
    cells[j] (see recon_cell), and its second derivative."""
    if cells[j, 0] == 0:
        return (cells[j, 1], cells[j, 2] + cells[j, 3], cells[j, 1] + cells[j, 2],
                cells[j, 2] - cells[j, 3], -2.0 * cells[j, 3])
    return (cells[j, 1], cells[j, 2] + cells[j, 3], cells[j, 4] + cells[j, 5],
            cells[j, 5] - cells[j, 3], -2.0 * cells[j, 3])


@njit(cache=CACHE, _nrt=False, inline="always")
def frontier_row(buf, cells, cidx, c, mask):
    """Row of cells holding the reconstruction of bridge-line cell c (the bridge reader's
    two cells, else the scratch row 8 refilled)."""
    if c == cidx[2]:
        return 4
    if c == cidx[2] + 1:
        return 5
    fill_cell(buf, L_YO, c, cells, 8)
    return 8


@njit(cache=CACHE, _nrt=False, inline="always")
def blep_skip(cells, xi_, c0):
    """Zero the boundary entries of the cells a jump of the reader skips (before c0)."""
    for c in range(max(xi_[XI_FRONT] + 1, c0 - BLEP_RING), c0):
        r = CELL_RING + (c & (BLEP_RING - 1))
        cells[r, 4] = 0.0
        cells[r, 5] = 0.0
        cells[r, 6] = 0.0


@njit(cache=CACHE, _nrt=False)
def blep_scan(buf, cells, cidx, xi_, mask, top, const):
    """Record every discontinuity of the bridge line's reconstruction up to cell ``top`` (the
    bridge reader's frontier) that is not recorded yet, oldest first: the jump, kink and
    bend at each cell boundary, and the sub-cell jump of each Harten cell.  With the
    constant reconstruction (``const``: lossless, on the grid) every boundary is a jump
    between cell values."""
    c0 = max(xi_[XI_FRONT] + 1, top - (xi_[XI_LAG] + BLEP_W + 2))
    if c0 > top:
        return
    blep_skip(cells, xi_, c0)
    if const:
        for c in range(c0, top + 1):
            r = CELL_RING + (c & (BLEP_RING - 1))
            cells[r, 4] = (buf[L_YO, ring_ix(c, mask)] if c >= 0 else 0.0) - (buf[L_YO, ring_ix(c - 1, mask)] if c >= 1 else 0.0)
            cells[r, 5] = 0.0
            cells[r, 6] = 0.0
        xi_[XI_FRONT] = top
        return
    j = frontier_row(buf, cells, cidx, c0 - 1, mask)
    _, _, vr, sr, cr = cell_ends(cells, j)
    for c in range(c0, top + 1):
        j = frontier_row(buf, cells, cidx, c, mask)
        vl, sl, v1, s1, c1 = cell_ends(cells, j)
        r = CELL_RING + (c & (BLEP_RING - 1))
        cells[r, 4] = vl - vr
        cells[r, 5] = sl - sr
        cells[r, 6] = c1 - cr
        if cells[j, 0] == 1:
            th = cells[j, 6]
            blep_record(cells, xi_, c + th, cells[j, 4] - cells[j, 1] + (cells[j, 5] - cells[j, 2]) * th,
                        cells[j, 5] - cells[j, 2])
        vr = v1
        sr = s1
        cr = c1
    xi_[XI_FRONT] = top


@njit(cache=CACHE, _nrt=False, inline="always")
def blep_weights(work, t):
    """The 2 W taps of the cell-boundary corrections at the sub-sample phase t (in table
    nodes, 0 <= t < BLEP_P) for the jump, the kink and the bend (work[W_BLEP], columns
    BLEP_COL + 0, 1, 2 x 2 W), interpolated from BLEP_TAPS.  They depend on t alone, so
    they are kept with t (columns 0, 1: valid flag, t) and recomputed only when the phase
    changes (a delay change); the same products as before, so bit for bit the same sums."""
    row = work[W_BLEP]
    if row[0] == 1.0 and row[1] == t:
        return row
    q = min(int(t), BLEP_P - 1)
    s = t - q
    s2 = s * s
    s3 = s2 * s
    w0 = 2.0 * s3 - 3.0 * s2 + 1.0
    w1 = 3.0 * s2 - 2.0 * s3
    d0 = (s3 - 2.0 * s2 + s) / BLEP_P
    d1 = (s3 - s2) / BLEP_P
    for j in range(2 * BLEP_W):
        row[BLEP_COL + j] = (w0 * BLEP_TAPS[0, q, j] + w1 * BLEP_TAPS[0, q + 1, j]
                             + d0 * BLEP_TAPS[1, q, j] + d1 * BLEP_TAPS[1, q + 1, j])
        row[BLEP_COL + 2 * BLEP_W + j] = (w0 * BLEP_TAPS[2, q, j] + w1 * BLEP_TAPS[2, q + 1, j]
                                          + d0 * BLEP_TAPS[0, q, j] + d1 * BLEP_TAPS[0, q + 1, j])
        row[BLEP_COL + 4 * BLEP_W + j] = (w0 * BLEP_TAPS[3, q, j] + w1 * BLEP_TAPS[3, q + 1, j]
                                          + d0 * BLEP_TAPS[4, q, j] + d1 * BLEP_TAPS[4, q + 1, j])
    row[0] = 1.0
    row[1] = t
    return row


@njit(cache=CACHE, _nrt=False, inline="always")
def blep_sum(cells, xi_, work, x):
    """The band-limiting corrections at the point x: for every discontinuity of the bridge
    line within BLEP_W of x, its jump x (H - step) + kink x (Q - ramp) + bend x (the half
    parabola's residual), H and Q the band-limited step and ramp (BLEP_TAB).  The cell
    boundaries lie at integers, so their 2 W taps share one interpolation weight
    (blep_weights); the sub-cell jumps are interpolated one by one and older ones leave
    their ring."""
    f0 = math.floor(x)
    wt = blep_weights(work, (x - f0) * BLEP_P)
    front = xi_[XI_FRONT]
    cb = int(f0) - BLEP_W + 1
    acc = 0.0
    # the taps whose cells are recorded and still in the ring
    for j in range(max(0, front - BLEP_RING + 1 - cb), min(2 * BLEP_W, front - cb + 1)):
        r = CELL_RING + ((cb + j) & (BLEP_RING - 1))
        # (j >= 0: unsigned indices, without numba's negative-index wraparound)
        acc += (cells[r, 4] * wt[uint64(BLEP_COL + j)] + cells[r, 5] * wt[uint64(BLEP_COL + 2 * BLEP_W + j)]
                + cells[r, 6] * wt[uint64(BLEP_COL + 4 * BLEP_W + j)])
    h = xi_[XI_JHEAD]
    e1 = xi_[XI_JTAIL]
    while h < e1 and cells[CELL_RING + (h & (BLEP_RING - 1)), 0] <= x - BLEP_W:
        h += 1
    xi_[XI_JHEAD] = h
    for e in range(h, e1):
        r = CELL_RING + (e & (BLEP_RING - 1))
        u = x - cells[r, 0]
        if u <= -BLEP_W:
            break
        if u >= 0.0:
            acc += cells[r, 1] * (blep_hermite(0, 1, u) - 1.0) + cells[r, 2] * (blep_hermite(2, 0, u) - u)
        else:
            acc += cells[r, 1] * blep_hermite(0, 1, u) + cells[r, 2] * blep_hermite(2, 0, u)
    return acc


@njit(cache=CACHE, _nrt=False, inline="always")
def bridge_output(mode, buf, taps, xi_, p, n, mask, cells, cidx, const, work):
    """The wave arriving at the bridge for the output: its point value at p (BRIDGE_POINT),
    or (BRIDGE_BLEP) band-limited at the lagged point p - lag, lag >= BLEP_W samples: the
    reconstruction's point value there plus, for every jump and kink of it within BLEP_W, the
    difference between the band-limited and the sharp step (ramp) at its sub-sample
    position.  The discontinuities are recorded as the bridge reader's frontier reaches
    them (blep_scan), so each cell is reconstructed once for them."""
    if const:
        v = exact_value(buf, taps, xi_, 2, p, n, mask)
    else:
        v = bridge_value(buf, taps, xi_, p, n, mask, cells, cidx, 0)
    if mode != BRIDGE_BLEP:
        return v
    x = p - xi_[XI_LAG]
    if const:
        blep_scan(buf, cells, cidx, xi_, mask, int(round(p)), True)
        f = exact_value(buf, taps, xi_, 2, x, n, mask)
    else:
        if p >= -4.0:                     # (bridge_value has reconstructed the frontier cell)
            blep_scan(buf, cells, cidx, xi_, mask, cidx[2] + 1, False)
        f = bridge_value(buf, taps, xi_, x, n, mask, cells, cidx, 1)
    return f + blep_sum(cells, xi_, work, x)


@njit(cache=CACHE, _nrt=False)
def travel_clock(buf, k, mask):
    """Travel clock at sample boundary k: distance run by the waves since t = 0 in
    samples of the rest wave speed (before the start the string was at rest)."""
    if k <= 0:
        return float(k)
    return buf[L_SIG, ring_ix(k, mask)]


@njit(cache=CACHE, _nrt=False)
def read_position(buf, mask, n, target, p_prev):
    """The fractional sample index p <= n with travel clock sigma(p) = target
    (sigma is linear between sample boundaries); searched from p_prev."""
    if target <= 0.0:
        return target
    k = min(int(math.floor(p_prev)), n - 1)
    while k > 0 and travel_clock(buf, k, mask) > target:
        k -= 1
    while k + 1 < n and travel_clock(buf, k + 1, mask) <= target:
        k += 1
    s0 = travel_clock(buf, k, mask)
    s1 = travel_clock(buf, k + 1, mask)
    return k + (target - s0) / (s1 - s0)


@njit(cache=CACHE, _nrt=False)
def mirror_value(buf, row, k, ph, mask):
    """Line ``row`` between the centres of cells k and k + 1 (fraction ph); 0 before the start."""
    x0 = buf[row, ring_ix(k, mask)] if k >= 0 else 0.0
    x1 = buf[row, ring_ix(k + 1, mask)] if k + 1 >= 0 else 0.0
    return x0 + ph * (x1 - x0)


@njit(cache=CACHE, _nrt=False)
def tension_integral(buf, mask, n, xi, db, dn, alpha):
    """I = int_0^1 (c u_x)^2 dx of the delay model's string at the start of step n.

    At a point at distance s from the bow on the bridge side the waves are
    the outgoing f(s) and the returning -f(2 xi - s) (reflected with -1, the
    same line), and c u_x = +-(f(s) + f(2 xi - s)) (a velocity wave v of
    speed c has u_x = -+ v / c); so the side's integral is
    (1/2) int_0^{2 xi} (f(s) + f(2 xi - s))^2 ds over the line's cells (the
    nut side likewise).  The partner of the outgoing cell a is the cell
    launched at the mirror position b = 2n - delay - 1 - a (cell centres: the
    cell just launched meets the wave being read), linearly interpolated.
    The lines hold each wave as it left the bow (the loss of the path is
    applied at its end); here a wave that has travelled s is given its loss:
    its deviation from the path's mean (DC, which does not decay) is scaled
    by exp(-alpha s), alpha = beta pi the fundamental's decay per unit distance
    (at the speed of exact_delays, 1).
    """
    acc = 0.0
    for q in range(2):
        delay = db if q == 0 else dn
        path = 2.0 * xi if q == 0 else 2.0 * (1.0 - xi)
        row = L_XB + q
        D = int(delay)
        ds = path / delay
        mean = 0.0
        for i in range(D):
            a_ = n - 1 - i
            if a_ >= 0:
                mean += buf[row, ring_ix(a_, mask)]
        mean /= D
        r = math.exp(-alpha * ds)
        ga = math.exp(-0.5 * alpha * ds)          # exp(-alpha s) at the cell's centre s
        e_path = math.exp(-alpha * path)
        b0 = n - delay                            # mirror of a = n - 1 - i is b0 + i
        k0 = int(math.floor(b0))
        ph = b0 - k0
        side = 0.0
        for i in range(D + 1):
            a_ = n - 1 - i
            if a_ < 0:
                break
            sm = (2.0 * mean + (buf[row, ring_ix(a_, mask)] - mean) * ga
                  + (mirror_value(buf, row, k0 + i, ph, mask) - mean) * (e_path / ga))
            side += (1.0 if i < D else delay - D) * sm * sm
            ga *= r
        acc += 0.5 * side * ds
    return acc


@njit(cache=CACHE, _nrt=False)
def tension_pump(buf, mask, n, db, dn, e):
    """The parametric term of a time-varying wave speed, over one step.

    For u_tt = c(t)^2 u_xx the velocity waves R, L (u_t = R + L,
    c u_x = L - R) obey R' = (c'/2c)(R - L) along their characteristics
    and L' = (c'/2c)(L - R): a tension change dc moves both waves at a
    point by (dc/2c)(R - L).  In a line the two waves at a point are the
    cell f(s) and the returning -f(2 xi - s) (its mirror partner, as in
    tension_integral), so every cell of the path gets e (f(s) + f(2 xi - s)),
    e = dc / 2c (a static shape's waves then scale with c, as c u_x must);
    updated in place (the order matters at O(e^2)).  The cells' running
    sums are brought up to date.
    """
    for q in range(2):
        delay = db if q == 0 else dn
        row = L_XB + q
        D = int(delay)
        b0 = n - delay
        k0 = int(math.floor(b0))
        ph = b0 - k0
        lo = n
        for i in range(D + 1):
            a_ = n - 1 - i
            if a_ < 0:
                break
            buf[row, ring_ix(a_, mask)] += e * (buf[row, ring_ix(a_, mask)] + mirror_value(buf, row, k0 + i, ph, mask))
            buf[L_JX + q, ring_ix(a_, mask)] *= 1.0 + e      # its recorded jump scales with it
            lo = a_
        srow = L_SB + q
        for k in range(lo, n):
            buf[srow, ring_ix(k + 1, mask)] = buf[srow, ring_ix(k, mask)] + buf[row, ring_ix(k, mask)]


@njit(cache=CACHE, _nrt=False)
def exact_tension(ctrl, s, n, law, buf, xf, xi_, gamma_, mmax, taps, mask, work, ftab, fkey, fint):
    """The Kirchhoff-Carrier string of section 5 in the delay model, for step n.

    Uniform tension T = 1 + (Gamma/2) int_0^1 u_x^2 dx (eqs. NLS-u-undamp,
    StringPDEDamp, as in bowsynth.reference.modal_string): with I = int (c u_x)^2 and
    c^2 = T, T = 1 + Gamma I / (2 T), so T = (1 + sqrt(1 + 2 Gamma I)) / 2.
    The waves travel at c = sqrt(T) (the undamped speed, as exact_delays at T = 1), so the
    delays become travel times: the travel clock sigma advances by c per sample and each
    line is read where sigma is its path length (in rest samples, exact_delays) behind.
    The gap at tension T is d = mu arccos(beta/c) / (pi sqrt(c^2 - beta^2))
    (eq. NLS-innerBC: a force mu lambda makes a slope jump mu lambda / T;
    theory.d_pm with gamma' = mu / c^2), and the bridge force T u_x(0) = 2 c x the arriving
    wave.  The parametric term of a time-varying speed is tension_pump; the
    loss filters keep the rest tension.  Returns 0, or ERR_TENSION when a delay became
    too short, ERR_WORK when the loss refits forced by the shrinking delays cost more
    than REFIT_DEBT_DECAY work units per sample (a run that would take minutes per
    second of sound).
    """
    mu = ctrl[C_MU, s]
    xi = ctrl[C_XI, s]
    dt = ctrl[C_DT, s]
    beta = ctrl[C_BETA, s]
    om = math.sqrt(1.0 - beta * beta)
    if n == 0:
        xf[XF_PB] = -xf[XF_DB]
        xf[XF_PN] = -xf[XF_DN]
        xf[XF_PO] = -xf[XF_DO]
    I = tension_integral(buf, mask, n, xi, n - xf[XF_PB], n - xf[XF_PN], beta * math.pi)
    T = 0.5 * (1.0 + math.sqrt(1.0 + 2.0 * gamma_ * I))
    c = math.sqrt(T)
    c_prev = xf[XF_C] if n > 0 else 1.0
    if c != c_prev:
        tension_pump(buf, mask, n, n - xf[XF_PB], n - xf[XF_PN], (c - c_prev) / (c + c_prev))
    wc = math.sqrt(T - beta * beta)
    s_n = travel_clock(buf, n, mask)
    buf[L_SIG, ring_ix(n + 1, mask)] = s_n + c
    rb, rn, ro = exact_delays(xi, dt)
    pb = read_position(buf, mask, n, s_n - rb, xf[XF_PB])
    pn = read_position(buf, mask, n, s_n - rn, xf[XF_PN])
    po = read_position(buf, mask, n, s_n - ro, xf[XF_PO])
    xf[XF_PB] = pb
    xf[XF_PN] = pn
    xf[XF_PO] = po
    db = n - pb
    dn = n - pn
    do = n - po
    xf[XF_C] = c
    if min(db, dn, do) < 4.0:
        return ERR_TENSION
    xf[XF_DB] = db
    xf[XF_DN] = dn
    xf[XF_DO] = do
    d = mu * math.acos(beta / c) / (math.pi * wc)
    xf[XF_D] = d
    hs, gm = fr_fold(d, law, ctrl[C_RATIO, s], ctrl[C_VC, s])
    xf[XF_HSTAR] = hs
    xf[XF_GMIN] = gm
    xi_[XI_RECON] = RECON_PPM
    xf[XF_DEBT] = max(0.0, xf[XF_DEBT] - REFIT_DEBT_DECAY)
    why = loss_refit_needed(xf, xi_, beta, xi, dt, db, dn, do)
    if why != 0:
        spent = xi_[XI_WORK]
        fresh = loss_update(why, beta, om, dt, xi, db, dn, do, mmax, taps, xf, xi_, work, ftab, fkey, fint)
        if why == 2 and fresh:
            cost = xi_[XI_WORK] - spent       # the fit counts its own operations
            xf[XF_DEBT] += cost / REFIT_UNIT
            if xf[XF_DEBT] > REFIT_DEBT_MAX:
                return ERR_WORK
    return 0


@njit(cache=CACHE, _nrt=False, inline="always")
def end_step(buf, xf, xi_, n, mask, out_b, out_n, t_next):
    """Close step n: the outgoing cells (step means towards the bridge and the nut),
    their running sums, the sample count and the time."""
    buf[L_XB, ring_ix(n, mask)] = out_b
    buf[L_XN, ring_ix(n, mask)] = out_n
    buf[L_SB, ring_ix(n + 1, mask)] = buf[L_SB, ring_ix(n, mask)] + out_b
    buf[L_SN, ring_ix(n + 1, mask)] = buf[L_SN, ring_ix(n, mask)] + out_n
    xi_[XI_N] = n + 1
    xf[XF_T] = t_next


@njit(cache=CACHE, _nrt=False, error_model="numpy")
def exact_process(ctrl, s_begin, nsamp, law, buf, taps, xf, xi_, cells, cidx, work, out, ev_t, ev_k,
                  ev_lb, ev_la, ne0, mmax, bridge, gamma_, ftab, fkey, fint):
    """Run the exact delay model for the samples s_begin .. nsamp - 1 of a block (columns
    of ``ctrl`` and ``out``; the events are appended after the first ``ne0``).

    The two delay lines hold cell averages of the waves leaving the bow
    towards the bridge and the nut (a finite-volume representation: a jump
    inside a step keeps its exact position through the cell average).  The
    incoming waves are the ends' reflections (-1) of the delayed,
    loss-filtered outgoing waves, read from the cell reconstruction
    (piecewise parabolic, or a sub-cell jump).  The dense output of a step is
    that reconstruction itself: w(theta) = v0 - v_h(theta) is piecewise
    quadratic between the step's breakpoints (cell boundaries and jumps of
    the two lines).  On each piece every switch of the friction branch is a
    closed-form root of w(theta) = threshold; at a jump of w the contact is
    resolved again (McIntyre-Woodhouse); the step is split at every event,
    the friction integrated piecewise (3-point Gauss, exact in stick) and
    the outgoing cells receive the exact step means.  The jumps of the outgoing
    waves (every switch's, and those passing through the bow) are recorded with
    their positions (mark_jump), so the lines filter them as jumps and their
    readers find them where they are (jump_corrections, recon_cell).

    ``bridge``: the bridge-force output (the wave arriving at the bridge, T u_x(0) =
    2 c x its velocity): BRIDGE_OFF leaves it 0, BRIDGE_POINT its point value, BRIDGE_BLEP
    band-limited and xi_[XI_LAG] samples late (bridge_output).  ``gamma_`` > 0:
    the Kirchhoff-Carrier string (exact_tension, every step).  ``ftab, fkey, fint``:
    the voice's fit table (loss_update; zero entries: none).

    Returns the number of events recorded, or a failure code: ERR_SHORT_DELAY,
    ERR_EVENTS (event-buffer overflow), ERR_NONFINITE, ERR_TENSION, ERR_WORK
    (exact_tension).
    """
    mask = buf.shape[1] - 1
    cap = ev_t.shape[0]
    ne = ne0
    bps = work[W_BPS, :16]
    xi_[XI_SPEC] = 1 if gamma_ == 0.0 else 0   # the Kirchhoff-Carrier pump changes written cells
    for s in range(s_begin, nsamp):
        n = xi_[XI_N]
        changed = n == 0 or xi_[XI_PEND] == 2 or controls_changed(ctrl, s, xf, XF_PREV)
        if changed:
            if not exact_coefs(ctrl, s, law, xf, xi_, taps, mmax, mask, work, ftab, fkey, fint):
                return ERR_SHORT_DELAY
            for k in range(N_CTRL):
                xf[XF_PREV + k] = ctrl[k, s]
        cfac = 1.0
        if gamma_ > 0.0:
            code = exact_tension(ctrl, s, n, law, buf, xf, xi_, gamma_, mmax, taps, mask, work,
                                 ftab, fkey, fint)
            if code != 0:
                return code
            cfac = xf[XF_C]
        v0 = ctrl[C_V0, s]
        d = xf[XF_D]
        hs = xf[XF_HSTAR]
        gm = xf[XF_GMIN]
        r = ctrl[C_RATIO, s]
        vc = ctrl[C_VC, s]
        dts = ctrl[C_DT, s]
        t0 = xf[XF_T]
        const = xi_[XI_RECON] == RECON_CONSTANT
        nbp = 0
        fast = False                                  # the step needs no splitting
        buf[L_JX, ring_ix(n, mask)] = 0.0           # the step's jumps are recorded anew
        buf[L_JX + 1, ring_ix(n, mask)] = 0.0
        if const:
            kb = int(round(n - xf[XF_DB]))
            kn = int(round(n - xf[XF_DN]))
            exact_prepare(buf, taps, xi_, 0, kb, n, mask)
            exact_prepare(buf, taps, xi_, 1, kn, n, mask)
            mb = buf[L_YB, ring_ix(kb, mask)] if kb >= 0 else 0.0
            mn = buf[L_YN, ring_ix(kn, mask)] if kn >= 0 else 0.0
        else:
            mb, nbp = step_line(buf, taps, xi_, 0, n - xf[XF_DB], n, mask, cells, cidx, bps, nbp)
            mn, nbp = step_line(buf, taps, xi_, 1, n - xf[XF_DN], n, mask, cells, cidx, bps, nbp)
            # fast path: when the range of w over the whole step stays inside the current
            # branch, no switch can happen and the step needs no splitting
            br = xi_[XI_BRANCH]
            if d > 0.0 and br != BRANCH_FREE:
                lb_, hb_ = line_range(cells, 0, cells[0, 7] * -1.0)
                ln_, hn_ = line_range(cells, 1, cells[2, 7] * -1.0)
                wlo = v0 + lb_ + ln_
                whi = v0 + hb_ + hn_
                inside = False
                if br == 0:
                    inside = -d < wlo and whi < d
                elif br == 1:
                    inside = wlo > gm
                else:
                    inside = whi < -gm
                if inside:
                    bps[nbp] = 0.0                     # (a jump at the step's start too)
                    for q2 in range(nbp + 1):          # jumps passing through the bow
                        tq = bps[q2]
                        seen = tq > 1.0 - LINE_TOL      # at the next step's start: marked there
                        for q3 in range(q2):
                            if abs(bps[q3] - tq) < LINE_TOL:
                                seen = True
                        if not seen and line_jumps_at(cells, tq):
                            wl = v0 + line_at(cells, 0, tq, False) + line_at(cells, 1, tq, False)
                            wr = v0 + line_at(cells, 0, tq, True) + line_at(cells, 1, tq, True)
                            mark_line_jumps(buf, cells, xi_, n, tq, d * (fr_lambda(wr, d, law, r, vc, hs, br)
                                                                          - fr_lambda(wl, d, law, r, vc, hs, br)),
                                            mask)
                    w_first = v0 + line_at(cells, 0, 0.0, True) + line_at(cells, 1, 0.0, True)
                    lam_first = fr_lambda(w_first, d, law, r, vc, hs, br)
                    if br == 0:
                        lam_int = (v0 + mb + mn) / d
                    elif law == LAW_COULOMB:
                        lam_int = float(br)          # Coulomb slip: lambda = +-1 on the whole step
                    else:
                        # 3-point Gauss on each piece between breakpoints (w is at most
                        # quadratic there), as in the general path
                        bps[nbp] = 1.0
                        lam_int = 0.0
                        ta = 0.0
                        for pc in range(nbp + 1):
                            tb = 2.0
                            for q2 in range(nbp + 1):      # next breakpoint after ta
                                if ta < bps[q2] < tb:
                                    tb = bps[q2]
                            if tb > 1.0:
                                break
                            span = tb - ta
                            if span > 1e-12:
                                for g in range(3):
                                    x = ta + span * GAUSS3_X[g]
                                    wg = v0 + line_at(cells, 0, x, True) + line_at(cells, 1, x, True)
                                    lam_int += span * GAUSS3_W[g] * fr_lambda(wg, d, law, r, vc, hs, br)
                            ta = tb
                            if ta >= 1.0:
                                break
                    if not (math.isfinite(w_first) and math.isfinite(lam_int)):
                        return ERR_NONFINITE
                    w_end = v0 + line_at(cells, 0, 1.0, False) + line_at(cells, 1, 1.0, False)
                    xf[XF_LAM] = fr_lambda(w_end, d, law, r, vc, hs, br)
                    fast = True
        if not fast:
            bps[nbp] = 1.0
            nbp += 1
            # sort the breakpoints (a handful: insertion sort)
            for a_ in range(1, nbp):
                x = bps[a_]
                b_ = a_ - 1
                while b_ >= 0 and bps[b_] > x:
                    bps[b_ + 1] = bps[b_]
                    b_ -= 1
                bps[b_ + 1] = x
            br = xi_[XI_BRANCH]
            lam_int = 0.0
            th = 0.0
            lam_first = 0.0
            w_first = 0.0
            for piece in range(nbp):
                tb = bps[piece]
                if tb - th <= PIECE_MIN:
                    continue
                # w on [th, tb]: quadratic through three points (each line is at most quadratic here)
                if const:
                    wa = v0 + mb + mn
                    wq = wa
                    wb = wa
                else:
                    tm = 0.5 * (th + tb)
                    wa = v0 + line_at(cells, 0, th, True) + line_at(cells, 1, th, True)
                    wq = v0 + line_at(cells, 0, tm, True) + line_at(cells, 1, tm, True)
                    wb = v0 + line_at(cells, 0, tb, False) + line_at(cells, 1, tb, False)
                if not (math.isfinite(wa) and math.isfinite(wq) and math.isfinite(wb)):
                    return ERR_NONFINITE
                if d == 0.0:
                    # bow lifted (mu = 0): the string rings freely, no contact
                    br = BRANCH_FREE
                    xf[XF_LAM] = 0.0
                    if piece == 0 or th == 0.0:
                        w_first = wa
                        lam_first = 0.0
                    th = tb
                    continue
                # contact at the start of the piece (a jump of w or a control change may move it)
                nb = fr_resolve(wa, d, gm, br)
                if not const and line_jumps_at(cells, th):
                    mark_line_jumps(buf, cells, xi_, n, th, d * (fr_lambda(wa, d, law, r, vc, hs, nb if br != BRANCH_FREE
                                                                      else br) - xf[XF_LAM]), mask)
                if nb != br and br != BRANCH_FREE:
                    if ne >= cap:
                        return ERR_EVENTS
                    ev_t[ne] = t0 + th * dts
                    ev_k[ne] = EV_STICK if nb == 0 else (EV_SLIP if br == 0 else EV_JUMP)
                    ev_lb[ne] = xf[XF_LAM]
                    ev_la[ne] = fr_lambda(wa, d, law, r, vc, hs, nb)
                    ne += 1
                br = nb
                if th == 0.0:
                    w_first = wa
                    lam_first = fr_lambda(wa, d, law, r, vc, hs, br)
                # parabola in the local coordinate z in [0, 1]: w = wa + z (wb - wa) + cq z (1 - z)
                cq = 4.0 * (wq - 0.5 * (wa + wb))
                dw = wb - wa
                span = tb - th
                z = 0.0
                while True:
                    z_e = 2.0
                    nxt = br
                    if br == 0:
                        tu = first_crossing(wa, wb, cq, d, z, True)
                        td = first_crossing(wa, wb, cq, -d, z, False)
                        if tu < td:
                            z_e = tu
                            nxt = 1
                        elif td < 2.0:
                            z_e = td
                            nxt = -1
                    elif br == 1:
                        z_e = first_crossing(wa, wb, cq, gm, z, False)
                        nxt = 0
                    else:
                        z_e = first_crossing(wa, wb, cq, -gm, z, True)
                        nxt = 0
                    zb = min(z_e, 1.0)
                    seg = zb - z
                    if seg > 0.0 and span > 0.0:
                        for g in range(3):
                            x = z + seg * GAUSS3_X[g]
                            wg = wa + x * dw + cq * x * (1.0 - x)
                            lam_int += span * seg * GAUSS3_W[g] * fr_lambda(wg, d, law, r, vc, hs, br)
                    if z_e > 1.0:
                        break
                    we = wa + z_e * dw + cq * z_e * (1.0 - z_e)
                    if ne >= cap:
                        return ERR_EVENTS
                    ev_t[ne] = t0 + (th + z_e * span) * dts
                    ev_k[ne] = EV_STICK if nxt == 0 else EV_SLIP
                    # a slip branch ends at its fold, w = +-g_min: lambda = +-phi(h*) in closed form
                    # (the root there is a double one, and fr_lambda(we) would carry its
                    # sqrt(rounding) into the switch's recorded jump)
                    ev_lb[ne] = fr_lambda(we, d, law, r, vc, hs, br) if br == 0 else br * fr_phi(hs, law, r, vc)
                    ev_la[ne] = fr_lambda(we, d, law, r, vc, hs, nxt)
                    if not const:                  # the switch's jump d (lambda+ - lambda-) leaves both ways
                        dsw = d * (ev_la[ne] - ev_lb[ne])
                        mark_jump(buf, xi_, 0, n, th + z_e * span, dsw, JUMP_CANCEL * abs(dsw), mask)
                        mark_jump(buf, xi_, 1, n, th + z_e * span, dsw, JUMP_CANCEL * abs(dsw), mask)
                    ne += 1
                    br = nxt
                    z = z_e
                xf[XF_LAM] = fr_lambda(wb, d, law, r, vc, hs, br)
                th = tb
            xi_[XI_BRANCH] = br
        out[0, s] = v0 - w_first + d * lam_first
        out[1, s] = lam_first
        if bridge != BRIDGE_OFF:
            out[2, s] = 2.0 * cfac * bridge_output(bridge, buf, taps, xi_, n - xf[XF_DO], n, mask,
                                                   cells, cidx, const, work)
        end_step(buf, xf, xi_, n, mask, -mn + d * lam_int, -mb + d * lam_int, t0 + dts)
    return ne


@njit(cache=CACHE, _nrt=False, inline="always")
def clear_before(out, s1):
    """Zero a voice's three output rows before sample s1 (a voice that starts inside a block)."""
    for r in range(3):
        for s in range(s1):
            out[r, s] = 0.0


@njit(cache=CACHE, _nrt=False, inline="always")
def outputs_finite(out, s0, s1):
    """Whether a voice's three output rows are finite over the samples s0 .. s1 - 1."""
    for r in range(3):
        for s in range(s0, s1):
            if not math.isfinite(out[r, s]):
                return False
    return True


@njit(cache=CACHE, _nrt=False)
def exact_process_bank(ctrl, nsamp, active, xv, law, buf, taps, xf, xi_, cells, cidx, work, out,
                       ev_t, ev_k, ev_lb, ev_la, mmax, bridge, gamma_, ne, ftab, fkey, fint,
                       sched, window, grants, begin):
    """One block of every active exact voice of a bank (structure of arrays).

    The exact state arrays (``buf`` ... ``fint``, ``mmax``, ``bridge``, ``gamma_``) have
    one row per exact voice, row e belonging to voice ``xv[e]`` of the bank; the
    per-voice arrays (``ctrl``, ``out``, the event buffers, ``ne``, ``active``,
    ``begin``, ``law``) are indexed by the bank's voice number (in a bank of exact
    voices only, row e is voice e).  Voice v = xv[e] runs ``exact_process`` on its own
    slices with its own fit table (``ftab[e], fkey[e], fint[e]``), from sample
    ``begin[v]`` of the block on (a voice that starts inside the block; its columns
    before that are not touched).  The refit budget: the bank's clock
    (``sched[0]``, samples since the bank started) is cut into windows of
    ``window`` samples; at the start of each window every pending voice (one
    whose filters drifted out of tolerance and that found no table entry) may
    look the table up once more, and the first ``grants`` of them in round-robin
    order of the rows (from ``sched[1]``) may make one fresh fit (loss_update).  The block is
    processed window by window, all voices up to a window boundary before the
    grants of the next window, so the output depends neither on the block sizes
    nor on the order of the voices.  ``grants`` < 0: no budget (every voice
    refits at once, as a lone Voice).

    ``ne[v]`` receives its event count or failure code (ERR_*); a non-finite output
    sample gives ERR_NONFINITE.  Inactive voices are left untouched (their output rows too).
    Returns the number of exact voices that failed.
    """
    nx = buf.shape[0]
    for e in range(nx):
        v = xv[e]
        ne[v] = 0
        if grants < 0:
            xi_[e, XI_GRANT] = -1
        if active[v]:
            clear_before(out[v], min(begin[v], nsamp))
    s0 = 0
    while s0 < nsamp:
        clock = sched[0] + s0
        if grants >= 0 and clock % window == 0:
            for e in range(nx):
                xi_[e, XI_GRANT] = 0
            given = 0
            start = sched[1]
            for i in range(nx):
                e = (start + i) % nx
                if xi_[e, XI_PEND] != 0 and active[xv[e]]:
                    xi_[e, XI_PEND] = 2
                    if given < grants:
                        xi_[e, XI_GRANT] = 1
                        given += 1
                        sched[1] = (e + 1) % nx
        s1 = min(nsamp, s0 + window - clock % window) if grants >= 0 else nsamp
        for e in range(nx):
            v = xv[e]
            if not active[v] or ne[v] < 0 or begin[v] >= s1:
                continue
            sb = max(s0, begin[v])
            k = exact_process(ctrl[v], sb, s1, law[v], buf[e], taps[e], xf[e], xi_[e], cells[e],
                              cidx[e], work[e], out[v], ev_t[v], ev_k[v], ev_lb[v], ev_la[v], ne[v],
                              mmax[e], bridge[e], gamma_[e], ftab[e], fkey[e], fint[e])
            if k >= 0 and not outputs_finite(out[v], sb, s1):
                k = ERR_NONFINITE
            ne[v] = k
        s0 = s1
    sched[0] += nsamp
    failed = 0
    for e in range(nx):
        if active[xv[e]] and ne[xv[e]] < 0:
            failed += 1
    return failed


# ---------------------------------------------------------------------------
# rom: the section-5 reduced order model in the ybar coordinates
# ---------------------------------------------------------------------------
# float state: ybar1, ybar2, kappa, lambda, time, previous controls
RF_Y1, RF_Y2, RF_K, RF_L, RF_T, RF_PREV, RF_LEN = 0, 1, 2, 3, 4, 5, 5 + N_CTRL
# int state: sample count, branch
RI_N, RI_BRANCH, RI_LEN = 0, 1, 2
# coefficients
(CF_MU, CF_XI, CF_BETA, CF_GAMMA, CF_EPS, CF_S1, CF_S3, CF_P, CF_Q, CF_SIG, CF_R, CF_VC,
 CF_HSTAR, CF_GMIN, CF_HLO, CF_GZONE, CF_LEN) = range(17)

GL8_X = (-0.9602898564975363, -0.7966664774136267, -0.5255324099163290, -0.1834346424956498,
         0.1834346424956498, 0.5255324099163290, 0.7966664774136267, 0.9602898564975363)
GL8_W = (0.1012285362903763, 0.2223810344533745, 0.3137066458778873, 0.3626837833783620,
         0.3626837833783620, 0.3137066458778873, 0.2223810344533745, 0.1012285362903763)


@njit(cache=CACHE, _nrt=False)
def s3_sum(xi):
    """S3 = sum_{k>=2} sin^2(k pi xi) / (k^3 pi): 4096 terms plus the tail's mean 1/(4 K^2 pi).

    The tail after K terms is (1/2) sum 1/k^3 minus an oscillating part
    bounded by ~1/(K^3 sin(pi xi)); relative error below 1e-9 for
    1e-3 < xi < 1 - 1e-3 (theory.s3 is the double-precision reference).
    """
    acc = 0.0
    kmax = 4096
    for k in range(kmax, 1, -1):
        s = math.sin(k * math.pi * xi)
        acc += s * s / (k * k * k)
    return (acc + 0.25 / (kmax + 0.5) ** 2) / math.pi


@njit(cache=CACHE, _nrt=False)
def rom_coefs(ctrl, s, law, gamma_, eps, cf):
    mu = ctrl[C_MU, s]
    xi = ctrl[C_XI, s]
    beta = ctrl[C_BETA, s]
    cf[CF_MU] = mu
    cf[CF_XI] = xi
    cf[CF_BETA] = beta
    cf[CF_GAMMA] = gamma_
    cf[CF_EPS] = eps
    s1 = math.sin(math.pi * xi)
    cf[CF_S1] = s1
    cf[CF_S3] = s3_sum(xi) if (gamma_ > 0.0 and beta > 0.0) else 0.0
    cf[CF_P] = gamma_ * xi * (1.0 - xi) / 2.0
    cf[CF_Q] = xi * (1.0 - xi) - 2.0 * s1 * s1 / (math.pi * math.pi)
    cf[CF_SIG] = -2.0 * math.pi * beta
    cf[CF_R] = ctrl[C_RATIO, s]
    cf[CF_VC] = ctrl[C_VC, s]
    if gamma_ == 0.0:
        d = mu * math.acos(beta) / (math.pi * math.sqrt(1.0 - beta * beta))
        hs, gm = fr_fold(d, law, cf[CF_R], cf[CF_VC])
        cf[CF_HSTAR] = hs
        cf[CF_GMIN] = gm
        cf[CF_HLO] = fr_branch_floor(d, law, cf[CF_R], cf[CF_VC])
        cf[CF_GZONE] = fr_zone_edge(d, law, cf[CF_R], cf[CF_VC], hs)


@njit(cache=CACHE, _nrt=False)
def rom_gamma(lam, cf):
    """gamma(lambda): real root of p g^3 + g = lambda mu (eq. NLS gammaEquation)."""
    p = cf[CF_P]
    lm = lam * cf[CF_MU]
    if p == 0.0:
        return lm
    sp = math.sqrt(p)
    g = 2.0 / math.sqrt(3.0 * p) * math.sinh(math.asinh(1.5 * math.sqrt(3.0) * lm * sp) / 3.0)
    g -= (p * g * g * g + g - lm) / (1.0 + 3.0 * p * g * g)
    return g


@njit(cache=CACHE, _nrt=False)
def rom_c2(y1, g, cf):
    """Corrected c^2 = 1 + Gamma/2 (q gamma^2 + pi^2 ybar1^2 / 2) (eq. NLS-FinalWaveSpeed, corrected)."""
    return 1.0 + 0.5 * cf[CF_GAMMA] * (cf[CF_Q] * g * g + 0.5 * math.pi * math.pi * y1 * y1)


@njit(cache=CACHE, _nrt=False)
def rom_gap_density(c2, beta):
    """c^2 arccos(beta/c) / (pi sqrt(c^2 - beta^2)): d_pm = gamma' times this (eq. NLS-dPlusMinus)."""
    c = math.sqrt(c2)
    return c2 * math.acos(beta / c) / (math.pi * math.sqrt(c2 - beta * beta))


@njit(cache=CACHE, _nrt=False)
def rom_integrals(y1, g, cf):
    """Load-line integrals at fixed ybar1 from lambda = 0 to gamma(lambda) = g.

    Returns (D, Y2, dD/dybar1, dY2/dybar1) with D = int_0^lambda d_pm and
    Y2 = int_0^lambda D2y2* = y2*(ybar1, lambda) (eq. NLS-y2Star, corrected);
    with gamma' d lambda = d gamma both integrands are smooth in gamma
    (8-point Gauss-Legendre).
    """
    beta = cf[CF_BETA]
    if cf[CF_GAMMA] == 0.0:
        return g * rom_gap_density(1.0, beta), 0.0, 0.0, 0.0
    half = 0.5 * g
    gam = cf[CF_GAMMA]
    s1 = cf[CF_S1]
    kk = 4.0 * gam * beta * cf[CF_S3]
    D = 0.0
    Y2 = 0.0
    dD = 0.0
    dY = 0.0
    dc2 = 0.5 * gam * math.pi * math.pi * y1      # d c^2 / d ybar1
    for j in range(8):
        x = half * (1.0 + GL8_X[j])
        c2 = rom_c2(y1, x, cf)
        c = math.sqrt(c2)
        root = math.sqrt(c2 - beta * beta)
        ac = math.acos(beta / c)
        F = c2 * ac / (math.pi * root)
        # dF/dc2 of c2 acos(beta/c) / (pi sqrt(c2 - beta^2))
        dF = (ac / root - c2 * ac / (2.0 * root ** 3) + beta / (2.0 * root * root)) / math.pi
        Y = y1 - 2.0 * x * s1 / (math.pi * math.pi)
        D += GL8_W[j] * F
        Y2 += GL8_W[j] * kk * x * Y / c2
        dD += GL8_W[j] * dF * dc2
        dY += GL8_W[j] * kk * x * (1.0 / c2 - Y * dc2 / (c2 * c2))
    return half * D, half * Y2, half * dD, half * dY


@njit(cache=CACHE, _nrt=False)
def rom_lam_from_gamma(g, cf):
    return g * (1.0 + cf[CF_P] * g * g) / cf[CF_MU]


@njit(cache=CACHE, _nrt=False)
def rom_dpm(y1, lam, cf):
    """d_pm(ybar1, lambda) = gamma' c^2 arccos(beta/c) / (pi sqrt(c^2 - beta^2)) (eq. NLS-dPlusMinus)."""
    g = rom_gamma(lam, cf)
    gp = cf[CF_MU] / (1.0 + 3.0 * cf[CF_P] * g * g)
    return gp * rom_gap_density(rom_c2(y1, g, cf), cf[CF_BETA])


@njit(cache=CACHE, _nrt=False)
def rom_stick_lambda(w, y1, cf):
    """lambda with D(lambda) = w on the stick branch (h = 0)."""
    d0 = rom_dpm(y1, 0.0, cf)
    if cf[CF_GAMMA] == 0.0:
        return w / d0
    # Newton in gamma: dD/dgamma = c^2 acos(beta/c)/(pi sqrt(c^2-beta^2))
    g = rom_gamma(min(1.0, max(-1.0, w / d0)), cf)
    for _ in range(60):
        D, _a, _b, _c = rom_integrals(y1, g, cf)
        step = (D - w) / rom_gap_density(rom_c2(y1, g, cf), cf[CF_BETA])
        g -= step
        if abs(step) <= 1e-15 * (1.0 + abs(g)):
            break
    return rom_lam_from_gamma(g, cf)


@njit(cache=CACHE, _nrt=False)
def rom_slip_residual(x, w, y1, sgn, law, cf):
    """F(x) = x + sgn D(sgn phi(x)) - sgn w and F'(x) = 1 + d_pm phi'(x) (x = |h|)."""
    la = sgn * fr_phi(x, law, cf[CF_R], cf[CF_VC])
    D, _a, _b, _c = rom_integrals(y1, rom_gamma(la, cf), cf)
    F = x + sgn * D - sgn * w
    dF = 1.0 + rom_dpm(y1, la, cf) * fr_dphi(x, law, cf[CF_R], cf[CF_VC])
    return F, dF


@njit(cache=CACHE, _nrt=False)
def rom_slip_h(w, y1, sgn, law, cf):
    """Slip velocity x = |h| of the stable intersection: x + sgn D(sgn phi(x)) = sgn w.

    Gamma = 0: the closed-form load-line root.  Gamma > 0: Newton safeguarded by
    bisection on a bracket [lo, hi] of the stable branch (F(lo) <= 0 < F(hi)),
    started from the Gamma = 0 root with the gap at lambda = +-1.  Below the end of a
    branch without a fold the root is continued smoothly (fr_branch_floor).
    """
    r = cf[CF_R]
    vc = cf[CF_VC]
    if cf[CF_GAMMA] == 0.0:
        return fr_slip_root(sgn * w, rom_dpm(y1, 0.0, cf), law, r, vc, cf[CF_HLO])
    d1 = rom_dpm(y1, sgn * 1.0, cf)
    hs, gm = fr_fold(d1, law, r, vc)
    lo = fr_branch_floor(d1, law, r, vc)
    x = fr_slip_root(sgn * w, d1, law, r, vc, lo)
    # bracket: F < 0 below the stable root (down to the fold or the floor), F > 0 above
    F, dF = rom_slip_residual(lo, w, y1, sgn, law, cf)
    if F > 0.0 and hs <= 0.0:
        return lo              # far below the end of a branch without a fold
    if F > 0.0 and dF != 0.0:
        # near or past the fold: the branch ends at the minimum of F (golden section)
        a_ = 0.0
        b_ = max(2.0 * hs, 1e-6)
        gr = 0.6180339887498949
        for _ in range(80):
            c_ = b_ - gr * (b_ - a_)
            d_ = a_ + gr * (b_ - a_)
            fc, _u = rom_slip_residual(c_, w, y1, sgn, law, cf)
            fd, _u = rom_slip_residual(d_, w, y1, sgn, law, cf)
            if fc < fd:
                b_ = d_
            else:
                a_ = c_
        lo = 0.5 * (a_ + b_)
        F, dF = rom_slip_residual(lo, w, y1, sgn, law, cf)
        if F >= 0.0:
            return lo          # w at or below the fold: the branch's end point
    hi = max(x, lo) + 1e-3
    F, dF = rom_slip_residual(hi, w, y1, sgn, law, cf)
    while F <= 0.0:
        hi = 2.0 * hi + 1e-3
        F, dF = rom_slip_residual(hi, w, y1, sgn, law, cf)
    x = min(max(x, lo), hi)
    for _ in range(100):
        F, dF = rom_slip_residual(x, w, y1, sgn, law, cf)
        if F > 0.0:
            hi = x
        else:
            lo = x
        xn = x - F / dF if dF > 0.0 else 0.5 * (lo + hi)
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-15 * (1.0 + x) or hi - lo <= 1e-15 * (1.0 + x):
            x = xn
            break
        x = xn
    return x


@njit(cache=CACHE, _nrt=False)
def rom_fold(y1, law, cf):
    """(h*, g_min): fold of the slip+ branch in the load-line coordinate w = h + D(lambda)."""
    r = cf[CF_R]
    vc = cf[CF_VC]
    if cf[CF_GAMMA] == 0.0:
        return cf[CF_HSTAR], cf[CF_GMIN]
    d1 = rom_dpm(y1, 1.0, cf)
    if law == LAW_COULOMB:
        D, _a, _b, _c = rom_integrals(y1, rom_gamma(1.0, cf), cf)
        return 0.0, D
    hs, gm = fr_fold(d1, law, r, vc)
    # Newton on 1 + d_pm(phi(h)) phi'(h) = 0 (a few steps from the Gamma = 0 estimate)
    if hs > 0.0:
        for _ in range(30):
            la = fr_phi(hs, law, r, vc)
            e = 1.0 + rom_dpm(y1, la, cf) * fr_dphi(hs, law, r, vc)
            de = (rom_dpm(y1, la, cf) * (fr_dphi(hs + 1e-7, law, r, vc) - fr_dphi(hs - 1e-7, law, r, vc)) / 2e-7)
            if de == 0.0:
                break
            step = e / de
            hs = max(hs - step, 0.0)
            if abs(step) < 1e-14:
                break
    D, _a, _b, _c = rom_integrals(y1, rom_gamma(fr_phi(hs, law, r, vc), cf), cf)
    return hs, hs + D


@njit(cache=CACHE, _nrt=False)
def rom_lambda(y, br, v0, law, cf):
    """lambda slaved to the load-line coordinate w = v0 - s1 ytilde2 + kappatilde on branch br."""
    if cf[CF_MU] == 0.0 or br == BRANCH_FREE:
        return 0.0
    w = v0 - cf[CF_S1] * y[1] + y[2]
    if br == 0:
        return rom_stick_lambda(w, y[0], cf)
    x = rom_slip_h(w, y[0], br, law, cf)
    return br * fr_phi(x, law, cf[CF_R], cf[CF_VC])


@njit(cache=CACHE, _nrt=False)
def rom_physical(y, lam, cf):
    """(ybar2, kappa) from the load-line coordinates (ytilde2, kappatilde) and lambda."""
    D, Y2, _a, _b = rom_integrals(y[0], rom_gamma(lam, cf), cf)
    y2 = y[1] + Y2
    kap = y[2] - (D - cf[CF_S1] * Y2)
    return y2, kap


@njit(cache=CACHE, _nrt=False)
def rom_rhs(y, br, v0, law, cf, dy):
    """Right-hand side of the ROM in load-line coordinates; returns lambda.

    State (ybar1, ytilde2, kappatilde) with ytilde2 = ybar2 - y2*(ybar1, lambda)
    and kappatilde = kappa + int_0^lambda d_plus: a fast change of lambda
    moves ybar2 by D2y2* dlambda and kappa by -d_plus dlambda, so these
    combinations do not feel it and lambda becomes an algebraic function of
    w = h + int_0^lambda d_pm = v0 - s1 ytilde2 + kappatilde on the current
    branch of the friction law.  With G = c^2 (pi^2 ybar1 - 2 gamma s1)
    + 2 beta pi ybar2 (eqs. NLS-SimplifiedVF, NLS-ReducedModel-atStick with
    the missing s1 restored):
      ybar1' = ybar2,  ytilde2' = -G - (dY2/dybar1) ybar2,
      kappatilde' = sigma kappa / eps + (dD/dybar1 - s1 dY2/dybar1) ybar2.
    On the stick branch this is the paper's stick dynamics; in slip with the
    Coulomb law lambda = +-1 and it is the slip dynamics.
    """
    lam = rom_lambda(y, br, v0, law, cf)
    rom_rhs_at(y, lam, cf, dy)
    return lam


@njit(cache=CACHE, _nrt=False)
def rom_rhs_at(y, lam, cf, dy):
    """rom_rhs at a given lambda; returns dD/dybar1 (the load-line integral's derivative at
    fixed lambda)."""
    g = rom_gamma(lam, cf)
    D, Y2, dD, dY = rom_integrals(y[0], g, cf)
    s1 = cf[CF_S1]
    y2 = y[1] + Y2
    kap = y[2] - (D - s1 * Y2)
    c2 = rom_c2(y[0], g, cf)
    G = c2 * (math.pi * math.pi * y[0] - 2.0 * g * s1) + 2.0 * cf[CF_BETA] * math.pi * y2
    dy[0] = y2
    dy[1] = -G - dY * y2
    dy[2] = cf[CF_SIG] * kap / cf[CF_EPS] + (dD - s1 * dY) * y2
    return dD




@njit(cache=CACHE, _nrt=False)
def rom_has_fold(br, law, cf, y1):
    """True on a velocity-weakening slip branch whose friction law folds (it ends at h*)."""
    if br == 0 or br == BRANCH_FREE or law == LAW_COULOMB or cf[CF_MU] == 0.0:
        return False
    if cf[CF_GAMMA] == 0.0:
        return cf[CF_HSTAR] > 0.0
    hs, gm = fr_fold(rom_dpm(y1, br * 1.0, cf), law, cf[CF_R], cf[CF_VC])
    return hs > 0.0


@njit(cache=CACHE, _nrt=False)
def rom_zone_event(y, lam, br, v0, law, cf):
    """Positive outside a fold's zone on a folding slip branch, <= 0 inside it: the branch's
    slope 1 + d_pm phi'(x) minus ROM_FOLD_ZONE, x from phi's inverse of the state's slaved
    lambda (``lam``; nan: not known yet, then slaved here).  For Gamma = 0 the same sign as
    br w - g_zone, linear in the state, and lambda is not needed."""
    if cf[CF_GAMMA] == 0.0:
        return br * (v0 - cf[CF_S1] * y[1] + y[2]) - cf[CF_GZONE]
    if lam != lam:
        lam = rom_lambda(y, br, v0, law, cf)
    r = cf[CF_R]
    vc = cf[CF_VC]
    a = abs(lam) - r
    if a <= 0.0:
        return 1.0                     # phi -> r: far from the fold
    x = (1.0 - r) * vc / a - vc if law == LAW_HYPERBOLIC else -vc * math.log(a / (1.0 - r))
    return 1.0 + rom_dpm(y[0], lam, cf) * fr_dphi(max(x, 0.0), law, r, vc) - ROM_FOLD_ZONE


@njit(cache=CACHE, _nrt=False)
def rom_fold_rhs(x, Y, br, law, cf, dy, dY):
    """The slip dynamics with the slip velocity x = |h| as the independent variable.

    Y = (t, ybar1, ytilde2, kappatilde).  On the branch F(x, y) = x + sgn D(ybar1, sgn phi(x))
    - sgn w = 0, so x' = sgn (w' - dD/dybar1 ybar1') / F_x with F_x = 1 + d_pm phi'(x), which
    is infinite at the fold F_x = 0, where dt/dx = 1 / x' is 0: in x the solution is smooth up
    to and through the fold (t(x) has its maximum there), in t it has a square-root
    singularity.  dY/dx = (1, y') / x'.  Returns F_x.
    """
    lam = br * fr_phi(x, law, cf[CF_R], cf[CF_VC])
    dD = rom_rhs_at(Y[1:4], lam, cf, dy)
    Fx = 1.0 + rom_dpm(Y[1], lam, cf) * fr_dphi(x, law, cf[CF_R], cf[CF_VC])
    wdot = -cf[CF_S1] * dy[1] + dy[2] - dD * dy[0]
    tx = Fx / (br * wdot)
    dY[0] = tx
    for i in range(3):
        dY[i + 1] = dy[i] * tx
    return Fx


@njit(cache=CACHE, _nrt=False)
def rom_fold_rk4(x, dx, Y, dY0, br, law, cf, dy, kx, tmp, out):
    """One Runge-Kutta-4 step of rom_fold_rhs from (x, Y) to x + dx (dY0 = the rhs at x)."""
    for i in range(4):
        tmp[i] = Y[i] + 0.5 * dx * dY0[i]
    rom_fold_rhs(x + 0.5 * dx, tmp, br, law, cf, dy, kx[0])
    for i in range(4):
        tmp[i] = Y[i] + 0.5 * dx * kx[0, i]
    rom_fold_rhs(x + 0.5 * dx, tmp, br, law, cf, dy, kx[1])
    for i in range(4):
        tmp[i] = Y[i] + dx * kx[1, i]
    rom_fold_rhs(x + dx, tmp, br, law, cf, dy, kx[2])
    for i in range(4):
        out[i] = Y[i] + dx * (dY0[i] + 2.0 * kx[0, i] + 2.0 * kx[1, i] + kx[2, i]) / 6.0


@njit(cache=CACHE, _nrt=False)
def rom_fold_advance(y, br, v0, law, cf, span, hsub, enter, fx):
    """Advance slip near a fold in the slip velocity x, for at most ``span`` time units.

    Steps of dx with dt <= the substep ``hsub`` (shrinking as F_x does toward the fold, so that the
    steps in x stay proportional to the substep and the method keeps its order 4); a step
    that would pass the end of the span is shortened to end on it (t(x) is inverted on the
    step's cubic Hermite dense output, then Newton on the step itself), a step that reaches
    the fold ends on it exactly (the fold's x is h*, or for Gamma > 0 the root of F_x at the
    step's end, iterated).  ``enter``: the state was just put on the zone's edge (its first
    step is taken even if rounding left the slope a little above ROM_FOLD_ZONE).  ``fx`` is
    scratch (rom_work_shape rows FX_ROWS).

    Returns (time advanced, state): 1 the fold was reached (the branch ends there), 0 the span
    is done, -1 the state is not approaching a fold in the zone (integrate in t), -2 too many
    steps.
    """
    Y0 = fx[0, :4]
    Y1 = fx[1, :4]
    d0 = fx[2, :4]
    d1 = fx[3, :4]
    kx = fx[4:7, :4]
    tmp = fx[7, :4]
    dy = fx[8, :3]
    done = 0.0
    for n in range(ROM_MAX_FOLD_STEPS):
        w = v0 - cf[CF_S1] * y[1] + y[2]
        x0 = rom_slip_h(w, y[0], br, law, cf)
        Y0[0] = 0.0
        for i in range(3):
            Y0[i + 1] = y[i]
        Fx0 = rom_fold_rhs(x0, Y0, br, law, cf, dy, d0)
        if Fx0 <= 0.0:
            return done, 1                # at the fold (to rounding)
        if not (d0[0] < 0.0 and ((enter and n == 0) or Fx0 <= ROM_FOLD_ZONE)):
            return done, -1               # moving away from the fold, or left the zone
        if cf[CF_GAMMA] == 0.0:
            xf_ = cf[CF_HSTAR]
        else:
            xf_, _g = rom_fold(y[0], law, cf)
        if (x0 - xf_) * -d0[0] > 2.0 * ROM_FOLD_TIME:
            return done, -1               # the fold is not near in time (t(x) ~ quadratic)
        rest = span - done
        # aim past the span's end (then land on it) rather than fall short of it by rounding
        dx = min(1.5 * rest, hsub * Fx0 / ROM_FOLD_ZONE) / -d0[0]
        hit = x0 - dx <= xf_ + 0.25 * dx
        x1 = xf_ if hit else x0 - dx
        rom_fold_rk4(x0, x1 - x0, Y0, d0, br, law, cf, dy, kx, tmp, Y1)
        if not (0.0 < Y1[0] <= 4.0 * (x0 - x1) * -d0[0]):
            return done, -1               # x turns within the step (x' = 0): integrate in t
        if hit and cf[CF_GAMMA] > 0.0:
            for _it in range(4):          # the fold moves with ybar1: end on F_x = 0
                xn, _g = rom_fold(Y1[1], law, cf)
                if abs(xn - x1) <= 1e-14 * (1.0 + abs(x1)):
                    break
                x1 = xn
                rom_fold_rk4(x0, x1 - x0, Y0, d0, br, law, cf, dy, kx, tmp, Y1)
        if Y1[0] > rest:
            # end on the span: t(x1) passes it; invert t(x) on the Hermite dense output
            rom_fold_rhs(x1, Y1, br, law, cf, dy, d1)
            lo = 0.0
            hi = 1.0
            for _it in range(64):
                u = 0.5 * (lo + hi)
                tu = (u * u * (3.0 - 2.0 * u) * Y1[0]
                      + (x1 - x0) * (u * (1.0 - u) * (1.0 - u) * d0[0] + u * u * (u - 1.0) * d1[0]))
                if tu >= rest:
                    hi = u
                else:
                    lo = u
                if hi - lo <= 1e-15:
                    break
            xs = x0 + hi * (x1 - x0)
            rom_fold_rk4(x0, xs - x0, Y0, d0, br, law, cf, dy, kx, tmp, Y1)
            rom_fold_rhs(xs, Y1, br, law, cf, dy, d1)
            # the step ends at t = rest + err, err of the dense output's order (dx^4):
            # move along the solution to t = rest to first order in x (smooth in x)
            ex = -(Y1[0] - rest) / d1[0] if d1[0] != 0.0 else 0.0
            if abs(ex) > abs(xs - x0):
                ex = 0.0
            for i in range(3):
                y[i] = Y1[i + 1] + ex * d1[i + 1]
            return span, 0
        for i in range(3):
            y[i] = Y1[i + 1]
        done += Y1[0]
        if hit:
            return done, 1
        if done >= span:
            return span, 0
    return done, -2


@njit(cache=CACHE, _nrt=False)
def rom_event(y, br, v0, law, cf):
    """Event function of branch br, positive while it holds (linear in w for Gamma = 0).

    stick: D(1) - |w| (release at |lambda| = 1); slip+: w - g_min (fold, or
    h = 0 for laws without a fold); slip-: -w - g_min.
    """
    if cf[CF_MU] == 0.0 or br == BRANCH_FREE:
        return 1.0
    w = v0 - cf[CF_S1] * y[1] + y[2]
    if br == 0:
        D1, _a, _b, _c = rom_integrals(y[0], rom_gamma(1.0, cf), cf)
        return D1 - abs(w)
    hs, gm = rom_fold(y[0], law, cf)
    return br * w - gm


@njit(cache=CACHE, _nrt=False)
def rom_rk4(y, br, v0, law, cf, hstep, k1, k2, k3, k4, tmp, out):
    """One classical Runge-Kutta step of length hstep from y (k1 = f(y) given)."""
    for i in range(3):
        tmp[i] = y[i] + 0.5 * hstep * k1[i]
    rom_rhs(tmp, br, v0, law, cf, k2)
    for i in range(3):
        tmp[i] = y[i] + 0.5 * hstep * k2[i]
    rom_rhs(tmp, br, v0, law, cf, k3)
    for i in range(3):
        tmp[i] = y[i] + hstep * k3[i]
    rom_rhs(tmp, br, v0, law, cf, k4)
    for i in range(3):
        out[i] = y[i] + hstep * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0


@njit(cache=CACHE, _nrt=False)
def rom_is_linear(br, law, cf):
    """The ROM is a linear ODE in (ybar1, ytilde2, kappatilde) on stick and on Coulomb slip at Gamma = 0."""
    return cf[CF_GAMMA] == 0.0 and cf[CF_MU] > 0.0 and (br == 0 or (law == LAW_COULOMB and br != BRANCH_FREE))


@njit(cache=CACHE, _nrt=False)
def rom_matrix(br, cf, M):
    """Z' = M Z for Z = (ybar1, ytilde2, kappatilde, 1, v0) on a linear branch (Gamma = 0).

    stick: lambda = w / d with w = v0 - s1 ytilde2 + kappatilde;
    Coulomb slip: lambda = +-1.  G = pi^2 ybar1 - 2 mu lambda s1 + 2 beta pi ybar2,
    ytilde2' = -G, kappatilde' = sigma (kappatilde - d lambda) / eps.
    """
    for i in range(5):
        for j in range(5):
            M[i, j] = 0.0
    mu = cf[CF_MU]
    s1 = cf[CF_S1]
    beta = cf[CF_BETA]
    se = cf[CF_SIG] / cf[CF_EPS]
    d = mu * rom_gap_density(1.0, beta)
    pi2 = math.pi * math.pi
    M[0, 1] = 1.0
    M[1, 0] = -pi2
    M[1, 1] = -2.0 * beta * math.pi
    if br == 0:
        c = 2.0 * mu * s1 / d          # -G picks up +2 mu s1 lambda, lambda = w / d
        M[1, 1] += -c * s1
        M[1, 2] += c
        M[1, 4] += c
        M[2, 1] = se * s1               # kappatilde - d lambda = s1 ytilde2 - v0
        M[2, 4] = -se
    else:
        M[1, 3] = 2.0 * mu * s1 * br
        M[2, 2] = se
        M[2, 3] = -se * d * br


@njit(cache=CACHE, _nrt=False)
def expm5(A, h, out, tmp, term):
    """exp(A h) of a 5x5 matrix: scaling and squaring with an 18-term Taylor series."""
    nrm = 0.0
    for i in range(5):
        row = 0.0
        for j in range(5):
            row += abs(A[i, j]) * h
        nrm = max(nrm, row)
    sq = 0
    while nrm > 0.25:
        nrm *= 0.5
        sq += 1
    scale = h / (2.0 ** sq)
    for i in range(5):
        for j in range(5):
            out[i, j] = 1.0 if i == j else 0.0
            term[i, j] = out[i, j]
    for k in range(1, 19):
        for i in range(5):
            for j in range(5):
                acc = 0.0
                for m in range(5):
                    acc += term[i, m] * A[m, j]
                tmp[i, j] = acc * scale / k
        for i in range(5):
            for j in range(5):
                term[i, j] = tmp[i, j]
                out[i, j] += tmp[i, j]
    for _ in range(sq):
        for i in range(5):
            for j in range(5):
                acc = 0.0
                for m in range(5):
                    acc += out[i, m] * out[m, j]
                tmp[i, j] = acc
        for i in range(5):
            for j in range(5):
                out[i, j] = tmp[i, j]


@njit(cache=CACHE, _nrt=False)
def rom_linear_step(y, v0, P, out):
    """out = the (ybar1, ytilde2, kappatilde) part of P (y, 1, v0)."""
    for i in range(3):
        out[i] = P[i, 0] * y[0] + P[i, 1] * y[1] + P[i, 2] * y[2] + P[i, 3] + P[i, 4] * v0


@njit(cache=CACHE, _nrt=False)
def rom_next_branch(y, br, v0, law, cf):
    """Branch after the current one ends at an event (McIntyre-Woodhouse)."""
    w = v0 - cf[CF_S1] * y[1] + y[2]
    if br == 0:
        return 1 if w > 0.0 else -1
    return 0


@njit(cache=CACHE, _nrt=False)
def mode_propagator(w2, b, h, out, j):
    """Propagator of z'' + 2 b z' + w2 z = 0 over h (underdamped): out[0:4, j] = [[a, b], [c, d]]."""
    wd = math.sqrt(w2 - b * b)
    e = math.exp(-b * h)
    co = math.cos(wd * h)
    si = math.sin(wd * h)
    out[0, j] = e * (co + b / wd * si)
    out[1, j] = e * si / wd
    out[2, j] = -e * w2 / wd * si
    out[3, j] = e * (co - b / wd * si)


@njit(cache=CACHE, _nrt=False)
def modes_piece(zm, phi, use_cached, h, l0, l1, force_scale, cf, c2):
    """Advance the string's modes k = 2, 3, ... over h with lambda linear from l0 to l1.

    Mode k of eq. StringPDEDamp driven by the friction force mu lambda:
    z'' + 2 beta k pi z' + c^2 k^2 pi^2 z = 2 s_k mu lambda, integrated
    exactly (particular solution of the linear forcing plus the damped
    propagator).
    """
    nm = zm.shape[1]
    beta = cf[CF_BETA]
    for j in range(nm):
        k = j + 2
        w2 = c2 * (k * math.pi) ** 2
        b = beta * k * math.pi
        g = phi[4, j] * force_scale         # 2 sin(k pi xi)
        A = g * l0
        B = g * (l1 - l0) / h
        # particular solution of z'' + 2b z' + w2 z = A + B t
        zp0 = A / w2 - 2.0 * b * B / (w2 * w2)
        zpd = B / w2
        zp1 = zp0 + B * h / w2
        e0 = zm[0, j] - zp0
        e1 = zm[1, j] - zpd
        if not use_cached:
            mode_propagator(w2, b, h, phi, j)
        zm[0, j] = phi[0, j] * e0 + phi[1, j] * e1 + zp1
        zm[1, j] = phi[2, j] * e0 + phi[3, j] * e1 + zpd


@njit(cache=CACHE, _nrt=False)
def modes_sample(zm, phi_dt, phi_tmp, kt, kl, nk, dts, cf, c2):
    """Advance the modes over one sample along the knots (kt, kl) of lambda(t)."""
    mu = cf[CF_MU]
    for j in range(zm.shape[1]):
        phi_tmp[4, j] = phi_dt[4, j]
    if nk == 2 and kt[0] == 0.0 and kt[1] == dts:
        modes_piece(zm, phi_dt, True, dts, kl[0], kl[1], mu, cf, c2)
        return
    for q in range(0, nk - 1, 2):
        h = kt[q + 1] - kt[q]
        if h > 0.0:
            modes_piece(zm, phi_tmp, False, h, kl[q], kl[q + 1], mu, cf, c2)


@njit(cache=CACHE, _nrt=False)
def rom_switch(y, br, v0, law, cf, t_ev, t_knot, ne, nk, nm, ev_t, ev_k, ev_lb, ev_la, kt, kl):
    """End branch br at the state y (an event at time t_ev, t_knot into the sample): record
    the event and lambda's jump as two knots of lambda(t).  Returns (event count or a
    failure code, knot count, the new branch)."""
    lb = rom_lambda(y, br, v0, law, cf)
    nb = rom_next_branch(y, br, v0, law, cf)
    la = rom_lambda(y, nb, v0, law, cf)
    if ne >= ev_t.shape[0]:
        return ERR_EVENTS, nk, nb
    ev_t[ne] = t_ev
    ev_k[ne] = EV_STICK if nb == 0 else EV_SLIP
    ev_lb[ne] = lb
    ev_la[ne] = la
    if nk < ROM_MAX_KNOTS - 2:
        kt[nk] = t_knot
        kl[nk] = lb
        kt[nk + 1] = t_knot
        kl[nk + 1] = la
        nk += 2
    elif nm > 0:
        return ERR_KNOTS, nk, nb
    return ne + 1, nk, nb


ROM_MAX_EVENTS = 16     # switches located inside one substep
ROM_MAX_KNOTS = 40      # knots of lambda(t) per sample for the harmonic modes (work rows 20, 21)


FX_ROWS = slice(35, 44)  # rom_fold_advance's scratch rows


def rom_work_shape(n_modes):
    """Shape of rom_process's scratch array for ``n_modes`` harmonic modes."""
    return (44, max(n_modes, ROM_MAX_KNOTS))


@njit(cache=CACHE, _nrt=False)
def rom_process(ctrl, nsamp, law, gamma_, eps, nsub, y, xf, xi_, cf, zm, phi_dt, lin, lin_h, work,
                out, ev_t, ev_k, ev_lb, ev_la):
    """Run the section-5 ROM for ``nsamp`` samples (one block): ``rom_run`` from sample 0."""
    return rom_run(ctrl, 0, nsamp, law, gamma_, eps, nsub, y, xf, xi_, cf, zm, phi_dt, lin, lin_h, work,
                   out, ev_t, ev_k, ev_lb, ev_la, 0)


@njit(cache=CACHE, _nrt=False)
def rom_run(ctrl, s_begin, nsamp, law, gamma_, eps, nsub, y, xf, xi_, cf, zm, phi_dt, lin, lin_h, work,
            out, ev_t, ev_k, ev_lb, ev_la, ne0):
    """Run the section-5 ROM for the samples s_begin .. nsamp - 1 of a block (columns of
    ``ctrl`` and ``out``; the events are appended after the first ``ne0``).

    Each sample step is split into ``nsub`` substeps, integrated exactly
    where the ROM is linear (stick and Coulomb slip at Gamma = 0: the matrix
    exponential of the augmented system, cached per branch) and with
    Runge-Kutta-4 otherwise (velocity-weakening slip, Gamma > 0).  At every
    substep the branch's event function is checked; a sign change is
    located by bisection on the cubic Hermite dense output to 1e-15 of the
    substep, the substep is redone exactly to the event, the branch switches
    (lambda jumps along the load line where the friction law folds: w is
    continuous, lambda re-slaves to the new branch), and the substep goes on.
    Slip near a fold is integrated in the slip velocity instead of t
    (rom_fold_advance: smooth there, so the event times keep RK4's order).
    Returns the number of events, or a failure code: ERR_EVENTS (overflow),
    ERR_NONFINITE, ERR_SUBSTEP (more than ROM_MAX_EVENTS switches in one substep: a
    chattering contact), ERR_KNOTS (more switches in one sample than the modes' knot
    list holds), ERR_FOLD (more than ROM_MAX_FOLD_STEPS steps in the slip velocity
    within one substep).

    ``zm`` (2, K) holds the string's modes k = 2 .. K+1 driven by the ROM's
    friction force (the normal-bundle modes z of x = W(y, lambda) + z written
    in full modal coordinates); with K > 0 the bridge force is
    c^2 (pi ybar1 + sum_k k pi z_k) and carries the harmonics, with K = 0 it
    is the manifold's c^2 (gamma (1 - xi) + pi (ybar1 - 2 gamma s1/pi^2)).
    """
    cap = ev_t.shape[0]
    ne = ne0
    nm = zm.shape[1]
    phi_tmp = work[0:5, :nm]                  # scratch (rom_work_shape): no allocation here
    Mlin = work[5:10, :5]
    Plin = work[10:15, :5]
    etmp = work[15:20, :5]
    eterm = work[30:35, :5]
    kt = work[20, :ROM_MAX_KNOTS]
    kl = work[21, :ROM_MAX_KNOTS]
    c2_dt = -1.0
    k1 = work[22, :3]
    k2 = work[23, :3]
    k3 = work[24, :3]
    k4 = work[25, :3]
    tmp = work[26, :3]
    ynew = work[27, :3]
    f1 = work[28, :3]
    yh = work[29, :3]
    fx = work[FX_ROWS]
    for s in range(s_begin, nsamp):
        n = xi_[RI_N]
        changed = n == 0 or controls_changed(ctrl, s, xf, RF_PREV)
        v0 = ctrl[C_V0, s]
        dts = ctrl[C_DT, s]
        t0 = xf[RF_T]
        br = xi_[RI_BRANCH]
        if changed or v0 != xf[RF_PREV + C_V0]:
            # the physical state (ybar, kappa, lambda) is continuous across a control change
            if n > 0:
                y2p, kp = rom_physical(y, xf[RF_L], cf)
            else:
                y2p = 0.0
                kp = 0.0
            rom_coefs(ctrl, s, law, gamma_, eps, cf)
            for k in range(N_CTRL):
                xf[RF_PREV + k] = ctrl[k, s]
            for q in range(3):
                lin_h[q] = -1.0
            lam = xf[RF_L]
            D, Y2, _a, _b = rom_integrals(y[0], rom_gamma(lam, cf), cf)
            y[1] = y2p - Y2
            y[2] = kp + (D - cf[CF_S1] * Y2)
            w = v0 - cf[CF_S1] * y[1] + y[2]
            d0 = rom_dpm(y[0], 0.0, cf)
            if gamma_ == 0.0:
                gm = cf[CF_GMIN]
                dl = d0
            else:
                hs_, gm = rom_fold(y[0], law, cf)
                D1, _a, _b, _c = rom_integrals(y[0], rom_gamma(1.0, cf), cf)
                dl = D1
            # McIntyre-Woodhouse branch choice at the new w (stick limit D(1), fold g_min)
            if cf[CF_MU] == 0.0:
                nb = BRANCH_FREE
            elif br == 0:
                nb = 0 if abs(w) <= dl else (1 if w > 0.0 else -1)
            elif br == 1:
                nb = 1 if w >= gm else (0 if w >= -dl else -1)
            elif br == -1:
                nb = -1 if w <= -gm else (0 if w <= dl else 1)
            else:
                nb = 1 if w >= gm else (-1 if w <= -gm else 0)
            lam_new = rom_lambda(y, nb, v0, law, cf)
            if nb != br and br != BRANCH_FREE:
                if ne >= cap:
                    return ERR_EVENTS
                ev_t[ne] = t0
                ev_k[ne] = EV_STICK if nb == 0 else (EV_SLIP if br == 0 else EV_JUMP)
                ev_lb[ne] = lam
                ev_la[ne] = lam_new
                ne += 1
            br = nb
            xf[RF_L] = lam_new
        # outputs at the sample instant
        lam = xf[RF_L]
        s1 = cf[CF_S1]
        g = rom_gamma(lam, cf)
        y2p, kp = rom_physical(y, lam, cf)
        h = v0 - s1 * y2p + kp
        out[0, s] = v0 - h
        out[1, s] = lam
        c2 = rom_c2(y[0], g, cf)
        if nm > 0:
            acc = math.pi * y[0]
            for j in range(nm):
                acc += (j + 2) * math.pi * zm[0, j]
            out[2, s] = c2 * acc
            if c2 != c2_dt or changed:
                for j in range(nm):
                    mode_propagator(c2 * ((j + 2) * math.pi) ** 2, cf[CF_BETA] * (j + 2) * math.pi,
                                    dts, phi_dt, j)
                    phi_dt[4, j] = 2.0 * math.sin((j + 2) * math.pi * cf[CF_XI])
                c2_dt = c2
        else:
            out[2, s] = c2 * (g * (1.0 - cf[CF_XI]) + math.pi * (y[0] - 2.0 * g * s1 / (math.pi * math.pi)))
        kt[0] = 0.0
        kl[0] = lam
        nk = 1
        hs = dts / nsub
        for sub in range(nsub):
            tau = 0.0
            guard = 0
            to_x = False       # just entered a fold's zone: go on in the slip velocity
            while tau < hs and guard < ROM_MAX_EVENTS:
                guard += 1
                inside = False
                fold = rom_has_fold(br, law, cf, y[0])
                lam_y = rom_rhs(y, br, v0, law, cf, k1)
                ze = rom_zone_event(y, lam_y, br, v0, law, cf) if fold else 1.0
                if fold and (to_x or ze <= 0.0):
                    # near the fold: integrate in the slip velocity (rom_fold_advance)
                    adv, st = rom_fold_advance(y, br, v0, law, cf, hs - tau, hs, to_x, fx)
                    to_x = False
                    inside = st == -1 and adv == 0.0     # in the zone, but integrate in t
                    if st == -2:
                        return ERR_FOLD
                    if st == 0:
                        tau = hs
                        break
                    tau += adv
                    if st == 1:         # the slip branch ends at the fold
                        ne, nk, br = rom_switch(y, br, v0, law, cf, t0 + sub * hs + tau, sub * hs + tau,
                                                ne, nk, nm, ev_t, ev_k, ev_lb, ev_la, kt, kl)
                        if ne < 0:
                            return ne
                        continue
                    if tau >= hs:
                        break
                    lam_y = rom_rhs(y, br, v0, law, cf, k1)
                    ze = rom_zone_event(y, lam_y, br, v0, law, cf)
                step = hs - tau
                linear = rom_is_linear(br, law, cf)
                if linear:
                    # exact propagation of the linear phase: exp(M h), cached for the full substep
                    q = br + 1
                    if step == hs:
                        if lin_h[q] != hs:
                            rom_matrix(br, cf, Mlin)
                            expm5(Mlin, hs, lin[q], etmp, eterm)
                            lin_h[q] = hs
                        rom_linear_step(y, v0, lin[q], ynew)
                    else:
                        rom_matrix(br, cf, Mlin)
                        expm5(Mlin, step, Plin, etmp, eterm)
                        rom_linear_step(y, v0, Plin, ynew)
                else:
                    rom_rk4(y, br, v0, law, cf, step, k1, k2, k3, k4, tmp, ynew)
                # the event: the branch's end, or on a folding slip branch the zone's entry
                zone = fold and ze > 0.0 and not inside
                if zone:
                    ea = ze
                    eb = rom_zone_event(ynew, math.nan, br, v0, law, cf)
                else:
                    ea = rom_event(y, br, v0, law, cf)
                    eb = rom_event(ynew, br, v0, law, cf)
                if not (ea > 0.0 and eb <= 0.0):
                    for i in range(3):
                        y[i] = ynew[i]
                    tau = hs
                    break
                # locate the sign change on the cubic Hermite dense output
                rom_rhs(ynew, br, v0, law, cf, f1)
                lo = 0.0
                hi = 1.0
                for it in range(64):
                    u = 0.5 * (lo + hi)
                    h00 = (1.0 + 2.0 * u) * (1.0 - u) * (1.0 - u)
                    h10 = u * (1.0 - u) * (1.0 - u)
                    h01 = u * u * (3.0 - 2.0 * u)
                    h11 = u * u * (u - 1.0)
                    for i in range(3):
                        yh[i] = h00 * y[i] + h10 * step * k1[i] + h01 * ynew[i] + h11 * step * f1[i]
                    if zone:
                        eu = rom_zone_event(yh, math.nan, br, v0, law, cf)
                    else:
                        eu = rom_event(yh, br, v0, law, cf)
                    if eu <= 0.0:
                        hi = u
                    else:
                        lo = u
                    if hi - lo <= 1e-15:
                        break
                th = hi
                if linear:
                    rom_matrix(br, cf, Mlin)
                    expm5(Mlin, th * step, Plin, etmp, eterm)
                    rom_linear_step(y, v0, Plin, ynew)
                else:
                    rom_rk4(y, br, v0, law, cf, th * step, k1, k2, k3, k4, tmp, ynew)
                for i in range(3):
                    y[i] = ynew[i]
                tau += th * step
                if zone:
                    to_x = True
                    continue
                ne, nk, br = rom_switch(y, br, v0, law, cf, t0 + sub * hs + tau, sub * hs + tau,
                                        ne, nk, nm, ev_t, ev_k, ev_lb, ev_la, kt, kl)
                if ne < 0:
                    return ne
            if tau < hs:
                return ERR_SUBSTEP
            for i in range(3):
                if not math.isfinite(y[i]):
                    return ERR_NONFINITE
        xi_[RI_BRANCH] = br
        xf[RF_L] = rom_lambda(y, br, v0, law, cf)
        if nm > 0:
            kt[nk] = dts
            kl[nk] = xf[RF_L]
            nk += 1
            modes_sample(zm, phi_dt, phi_tmp, kt, kl, nk, dts, cf, c2)
            for j in range(nm):
                if not math.isfinite(zm[0, j]):
                    return ERR_NONFINITE
        xi_[RI_N] = n + 1
        xf[RF_T] = t0 + dts
    return ne


@njit(cache=CACHE, _nrt=False)
def rom_process_bank(ctrl, nsamp, active, rv, law, gamma_, eps, nsub, y, xf, xi_, cf, zm, phi_dt,
                     moff, lin, lin_h, work, out, ev_t, ev_k, ev_lb, ev_la, ne, begin):
    """One block of every active rom voice of a bank (structure of arrays).

    Row r of the rom state arrays (``y, xf, xi_, cf, lin, lin_h, work``, ``gamma_,
    eps, nsub``) belongs to voice ``rv[r]`` of the bank (the per-voice arrays as in
    exact_process_bank).  The harmonic modes of row r are ``moff[r + 1] - moff[r]`` = K
    columns stored flat: ``zm[2 moff[r]:2 moff[r + 1]]`` is its (2, K) array,
    ``phi_dt[5 moff[r]:5 moff[r + 1]]`` its (5, K) one (C-contiguous, the arrays of a
    lone Voice), so that each voice runs the very ``rom_run`` a lone Voice runs, from
    sample ``begin[v]`` on.  The rom has no loss filters: no budget, one call per voice
    per block.  ``ne[v]``: events or failure code (a non-finite output: ERR_NONFINITE).
    Returns the number of rom voices that failed.
    """
    failed = 0
    for r in range(y.shape[0]):
        v = rv[r]
        ne[v] = 0
        if not active[v]:
            continue
        clear_before(out[v], min(begin[v], nsamp))
        sb = begin[v]
        if sb >= nsamp:
            continue
        o0 = moff[r]
        nm = moff[r + 1] - o0
        z = zm[2 * o0:2 * o0 + 2 * nm].reshape((2, nm))
        ph = phi_dt[5 * o0:5 * o0 + 5 * nm].reshape((5, nm))
        k = rom_run(ctrl[v], sb, nsamp, law[v], gamma_[r], eps[r], nsub[r], y[r], xf[r], xi_[r], cf[r],
                    z, ph, lin[r], lin_h[r], work[r], out[v], ev_t[v], ev_k[v], ev_lb[v], ev_la[v], 0)
        if k >= 0 and not outputs_finite(out[v], sb, nsamp):
            k = ERR_NONFINITE
        ne[v] = k
        if k < 0:
            failed += 1
    return failed


@njit(cache=CACHE, _nrt=False)
def bank_process(ctrl, nsamp, active, begin, law, ne, out, ev_t, ev_k, ev_lb, ev_la,
                 xv, buf, taps, xf, xi_, cells, cidx, work, mmax, bridge, gamma_, ftab, fkey, fint,
                 sched, window, grants,
                 rv, r_gamma, r_eps, r_nsub, r_y, r_xf, r_xi, r_cf, r_zm, r_phi, r_moff, r_lin, r_lin_h,
                 r_work):
    """One block of every active voice of a VoiceBank, exact and rom voices mixed: the
    exact rows (exact_process_bank, with the refit budget) and the rom rows
    (rom_process_bank).  The voices are independent, so the order of the two parts
    changes nothing.  Returns the number of voices that failed (``ne[v]`` < 0)."""
    failed = exact_process_bank(ctrl, nsamp, active, xv, law, buf, taps, xf, xi_, cells, cidx, work,
                                out, ev_t, ev_k, ev_lb, ev_la, mmax, bridge, gamma_, ne, ftab, fkey,
                                fint, sched, window, grants, begin)
    failed += rom_process_bank(ctrl, nsamp, active, rv, law, r_gamma, r_eps, r_nsub, r_y, r_xf, r_xi,
                               r_cf, r_zm, r_phi, r_moff, r_lin, r_lin_h, r_work, out, ev_t, ev_k,
                               ev_lb, ev_la, ne, begin)
    return failed


@njit(cache=CACHE, _nrt=False)
def control_bounds(ctrl, i0, n, lo, hi):
    """Row-wise minimum and maximum of ctrl[:, i0:n] (both NaN where a row holds a NaN).

    Four interleaved running minima and maxima and a NaN count without a branch: the
    comparisons of one sample do not wait for the previous one's (with one chain and a
    branch this pass was 6-7 % of a steady voice's time in benchmarks/perf_profile.py, whose
    long control arrays make it memory-bound; a render's blocks are short)."""
    for k in range(ctrl.shape[0]):
        row = ctrl[k]
        a0 = a1 = a2 = a3 = math.inf
        b0 = b1 = b2 = b3 = -math.inf
        bad = 0
        i = i0
        while i + 4 <= n:
            x0 = row[i]
            x1 = row[i + 1]
            x2 = row[i + 2]
            x3 = row[i + 3]
            a0 = x0 if x0 < a0 else a0
            a1 = x1 if x1 < a1 else a1
            a2 = x2 if x2 < a2 else a2
            a3 = x3 if x3 < a3 else a3
            b0 = x0 if x0 > b0 else b0
            b1 = x1 if x1 > b1 else b1
            b2 = x2 if x2 > b2 else b2
            b3 = x3 if x3 > b3 else b3
            bad += (x0 != x0) + (x1 != x1) + (x2 != x2) + (x3 != x3)
            i += 4
        while i < n:
            x0 = row[i]
            a0 = x0 if x0 < a0 else a0
            b0 = x0 if x0 > b0 else b0
            bad += x0 != x0
            i += 1
        if bad > 0:
            lo[k] = math.nan
            hi[k] = math.nan
        else:
            lo[k] = min(min(a0, a1), min(a2, a3))
            hi[k] = max(max(b0, b1), max(b2, b3))


@njit(cache=CACHE, _nrt=False)
def controls_check(ctrl, n, active, law, ranges, longest, lo, hi, begin):
    """Validate the control blocks ctrl[v, :, begin[v]:n] of the active voices in one pass.

    ``ranges[row]`` = (a, b, a_open, b_open): every value of the row must lie in
    that interval (NaN never does); the friction rows are skipped for Coulomb
    voices (unused).  ``longest[v]``: the longest delay (samples) the voice's lines
    hold, needed 2 / dt_min, the round trip (inf: no lines).  ``lo``, ``hi``
    (voices, N_CTRL) receive the row bounds.  Returns -1, or v * (N_CTRL + 1) + row of
    the first violation (row N_CTRL: the delay lines are too short).
    """
    for v in range(ctrl.shape[0]):
        if not active[v] or begin[v] >= n:
            continue
        control_bounds(ctrl[v], begin[v], n, lo[v], hi[v])
        for row in range(ctrl.shape[1]):
            if (row == C_RATIO or row == C_VC) and law[v] == LAW_COULOMB:
                continue
            a = ranges[row, 0]
            b = ranges[row, 1]
            for x in (lo[v, row], hi[v, row]):
                ok = (a < x if ranges[row, 2] != 0.0 else a <= x) and \
                     (x < b if ranges[row, 3] != 0.0 else x <= b)
                if not ok:                  # NaN fails every comparison
                    return v * (ctrl.shape[1] + 1) + row
        if longest[v] < math.inf:
            need = 2.0 / lo[v, C_DT]
            if need > longest[v] * (1.0 + 1e-12):
                return v * (ctrl.shape[1] + 1) + ctrl.shape[1]
    return -1
