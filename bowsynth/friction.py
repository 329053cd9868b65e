r"""Friction laws and the load-line contact solver of the bow-string contact.

Conventions (dimensionless, see ``DESIGN.md`` sections 1-3 and the paper's
eq. ``NLS-innerBC``): the friction force on the string is ``F = mu * lambda``
with the *normalised friction* ``lambda``, ``|lambda| <= 1``. The relative
(sliding) velocity is ``h = v0 - v`` with ``v0`` the signed bow velocity and
``v = u_t(xi, t)`` the contact velocity of the string. The friction graph is

* stick: ``h = 0`` and ``-1 <= lambda <= 1``;
* slip:  ``h != 0`` and ``lambda = sign(h) * phi(|h|)``,

with ``phi(0+) = 1`` and ``phi`` non-increasing towards ``r = mu_d / mu_s``:

* ``"coulomb"``:     ``phi(v) = 1`` (the paper's law, static = kinetic);
* ``"hyperbolic"``:  ``phi(v) = r + (1 - r) vc / (vc + v)``;
* ``"exponential"``: ``phi(v) = r + (1 - r) exp(-v / vc)``.

Load line
---------
Whatever the string model, the contact velocity responds *instantaneously*
and linearly to ``lambda`` through a positive gap ``d``:
``v = v_free + d * lambda``, where ``v_free`` is the contact velocity that
would hold at the same instant with ``lambda = 0`` (all the history of the
string kept). For the lossless linear string ``d = mu / 2`` (the normal
discontinuity gap, eq. ``Trivial Discontinuity Gap`` times ``mu``); for a
time-stepped modal string ``d`` is the end-of-step response of the contact
velocity to a unit ``lambda`` held over the step. Writing

.. math:: w = v_0 - v_\mathrm{free}

(the relative velocity that would hold with ``lambda = 0``), the load line is
``h = w - d * lambda`` and the *contact problem* is to find ``(h, lambda)`` on
both the friction graph and the load line:

* stick solution iff ``|w| <= d``: ``h = 0``, ``lambda = w / d``;
* slip+ solutions: ``h > 0`` with ``g(h) := h + d * phi(h) = w``;
* slip- solutions: ``h < 0`` with ``g(|h|) = -w`` (mirror image).

For the convex laws above ``g`` is convex on ``h > 0`` with ``g(0+) = d``.
If ``g'(0+) = 1 - d (1 - r) / vc < 0`` (velocity weakening steeper than
``-1/d``) the slip+ branch *folds*: ``g`` has a minimum ``g_min < d`` at
``h_fold > 0`` and for ``g_min < w < d`` there are two slip+ roots, a stable
one (``h > h_fold``, ``1 + d phi'(h) > 0``) and an unstable one
(``0 < h < h_fold``); together with the stick solution that makes three.
Closed forms, with ``s = sqrt(d (1 - r) vc)``:

* hyperbolic: ``h_fold = s - vc``, ``g_min = d r - vc + 2 s``;
* exponential: ``h_fold = vc ln(d (1 - r) / vc)``, ``g_min = h_fold + d r + vc``.

Otherwise (Coulomb included) there is exactly one solution for every ``w``;
with ``d = 0`` the Coulomb law would leave ``lambda`` undetermined in stick,
which is why the paper's construction needs ``d > 0``.

Jump rule
---------
:func:`resolve_contact` implements the McIntyre-Woodhouse rule: keep the
current branch (its stable root) while it exists; when it ceases to exist,
jump along the load line to the solution met first in the direction of
motion. "Direction of motion" is that of the fast relaxation
``epsilon dh/dt = w - h - d lambda(h)`` along the load line started at the end
of the branch that ceased: a stick phase ends with ``|w| > d`` and ``h`` moves
away from 0 towards the sign of ``w``; a slip+ phase ends with
``w < g(h)`` for every ``h > 0``, so ``h`` decreases, is caught by stick if
``|w| <= d`` and otherwise crosses to the (unique, stable) slip- root. The
unstable middle roots repel the relaxation and are never selected.

All root finding is done in double precision to (nearly) machine accuracy:
closed-form starting values (a cancellation-free quadratic for the hyperbolic
law, Lambert W for the exponential law) refined by a bracketed, safeguarded
Newton iteration on a residual written so that it is accurate near
``h = 0`` (``g(h) - w = (d - w) + h + d (phi(h) - 1)`` with ``phi - 1``
evaluated without cancellation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, NamedTuple

import numpy as np

from bowsynth.errors import ParameterError
from bowsynth.validate import number

__all__ = [
    "LAWS",
    "BRANCHES",
    "FrictionLaw",
    "friction_law",
    "phi",
    "dphi",
    "phi_hyperbolic",
    "dphi_hyperbolic",
    "phi_exponential",
    "dphi_exponential",
    "ContactSolution",
    "ContactState",
    "contact_solutions",
    "resolve_contact",
]

LAWS = ("coulomb", "hyperbolic", "exponential")
BRANCHES = ("stick", "slip+", "slip-")

_EPS = np.finfo(float).eps


# ---------------------------------------------------------------------------
# the laws, vectorised


def _as_speed(v):
    v = np.asarray(v, dtype=float)
    if np.any(v < 0):
        raise ParameterError("v (slip speed |h|) must be >= 0, got a negative value")
    return v


def phi_hyperbolic(v, ratio, vc):
    """Hyperbolic law ``phi(v) = r + (1 - r) vc / (vc + v)`` for ``v >= 0``.

    Parameters
    ----------
    v : array_like
        Slip speed ``|h| >= 0``.
    ratio : float
        ``r = mu_d / mu_s`` in ``[0, 1]``.
    vc : float
        Characteristic velocity ``> 0``.

    Returns
    -------
    numpy.ndarray or float
        ``phi(v)``, same shape as ``v``.
    """
    v = _as_speed(v)
    return (ratio + (1.0 - ratio) * vc / (vc + v))[()]


def dphi_hyperbolic(v, ratio, vc):
    """Derivative ``phi'(v) = -(1 - r) vc / (vc + v)^2`` of the hyperbolic law."""
    v = _as_speed(v)
    return (-(1.0 - ratio) * vc / (vc + v) ** 2)[()]


def phi_exponential(v, ratio, vc):
    """Exponential law ``phi(v) = r + (1 - r) exp(-v / vc)`` for ``v >= 0``.

    Parameters are as for :func:`phi_hyperbolic`.
    """
    v = _as_speed(v)
    return (ratio + (1.0 - ratio) * np.exp(-v / vc))[()]


def dphi_exponential(v, ratio, vc):
    """Derivative ``phi'(v) = -(1 - r) exp(-v / vc) / vc`` of the exponential law."""
    v = _as_speed(v)
    return (-(1.0 - ratio) * np.exp(-v / vc) / vc)[()]


# ---------------------------------------------------------------------------
# contact records


class ContactSolution(NamedTuple):
    """One intersection of the load line with the friction graph.

    Attributes
    ----------
    branch : str
        ``"stick"``, ``"slip+"`` or ``"slip-"``.
    h : float
        Relative velocity ``v0 - v`` (0 in stick).
    lam : float
        Normalised friction ``lambda``.
    stable : bool
        ``True`` for stick and for slip roots with ``1 + d phi'(|h|) > 0``
        (the root that the McIntyre-Woodhouse rule can follow); the double
        root at the fold (``w = g_min``) is reported once, as stable.
    """

    branch: str
    h: float
    lam: float
    stable: bool


class ContactState(NamedTuple):
    """Result of :func:`resolve_contact`; unpacks as ``(h, lam, branch, jumped)``.

    Attributes
    ----------
    h : float
        Relative velocity ``v0 - v``.
    lam : float
        Normalised friction ``lambda``.
    branch : str
        Branch of the returned solution.
    jumped : bool
        ``True`` when the transition is a jump along the load line, i.e.
        ``(h, lambda)`` is discontinuous even for a continuously varying
        ``w``: leaving stick or leaving slip when the law folds at this ``d``
        (``d (1 - r) > vc``), and any direct slip+ <-> slip- transition.
        Coulomb (and non-folding) stick <-> slip transitions at ``|w| = d``
        are continuous and have ``jumped = False``.
    """

    h: float
    lam: float
    branch: str
    jumped: bool


# ---------------------------------------------------------------------------
# scalar root finding


def _safeguarded(res, dres, lo, hi, x0, increasing, ftol=0.0):
    """Root of the monotone ``res`` on ``[lo, hi]`` (rtsafe: Newton + bisection).

    Stops when ``|res| <= ftol`` (the rounding level of ``res``), when the
    Newton step is below 2 ulp, or when the bracket is 2 ulp wide. If ``res``
    has no sign change on the bracket (only possible through rounding at a
    fold or at ``h = 0``) the end point is returned.
    """
    flo = res(lo)
    fhi = res(hi)
    if increasing:
        if flo >= 0.0:
            return lo
        if fhi <= 0.0:
            return hi
    else:
        if flo <= 0.0:
            return lo
        if fhi >= 0.0:
            return hi
    x = x0
    if not (lo <= x <= hi):
        x = 0.5 * (lo + hi)
    best, fbest = x, math.inf
    for _ in range(100):
        f = res(x)
        af = abs(f)
        if af < fbest:
            best, fbest = x, af
        if af <= ftol:
            return x
        if (f > 0.0) == increasing:
            hi = x
        else:
            lo = x
        df = dres(x)
        xn = x - f / df if df != 0.0 else math.nan
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 2.0 * _EPS * abs(x) or hi - lo <= 2.0 * _EPS * max(abs(lo), abs(hi)):
            f = res(xn)
            if abs(f) < fbest:
                best = xn
            return best
        x = xn
    return best


def _ftol(w, d):
    """Residual below which ``g(h) - w`` is rounding noise (half an ulp of its terms)."""
    return 0.5 * _EPS * (abs(w) + d)


# ---------------------------------------------------------------------------
# the law record


@dataclass(frozen=True)
class FrictionLaw:
    """A validated friction law; build it with :func:`friction_law`.

    Attributes
    ----------
    law : str
        One of :data:`LAWS`.
    ratio : float
        ``r = mu_d / mu_s`` in ``[0, 1]`` (1 for Coulomb).
    vc : float
        Characteristic slip velocity ``> 0`` (``inf`` for Coulomb).
    """

    law: str
    ratio: float = 1.0
    vc: float = math.inf

    # -- public, vectorised -------------------------------------------------
    @property
    def spec(self):
        """The spec (``"coulomb"`` or a mapping) that rebuilds this law."""
        if self.law == "coulomb":
            return "coulomb"
        return {"law": self.law, "ratio": self.ratio, "vc": self.vc}

    def phi(self, v):
        """Slip friction ``phi(v)`` for slip speed ``v = |h| >= 0`` (vectorised)."""
        if self.law == "coulomb":
            return np.ones_like(_as_speed(v))[()]
        if self.law == "hyperbolic":
            return phi_hyperbolic(v, self.ratio, self.vc)
        return phi_exponential(v, self.ratio, self.vc)

    def dphi(self, v):
        """Derivative ``phi'(v)`` for ``v >= 0`` (vectorised; 0 for Coulomb)."""
        if self.law == "coulomb":
            return np.zeros_like(_as_speed(v))[()]
        if self.law == "hyperbolic":
            return dphi_hyperbolic(v, self.ratio, self.vc)
        return dphi_exponential(v, self.ratio, self.vc)

    def lam_slip(self, h):
        """``lambda = sign(h) phi(|h|)`` on the slip branches (vectorised, ``h != 0``)."""
        h = np.asarray(h, dtype=float)
        return (np.sign(h) * self.phi(np.abs(h)))[()]

    def g(self, h, d):
        """Slip+ branch of the load-line map, ``g(h) = h + d phi(h)``, ``h >= 0``."""
        return (np.asarray(h, dtype=float) + d * self.phi(h))[()]

    def has_fold(self, d):
        """Whether the slip branches fold at gap ``d`` (``d (1 - r) > vc``)."""
        return self.law != "coulomb" and d * (1.0 - self.ratio) > self.vc

    def fold(self, d):
        """Fold of the slip+ branch at gap ``d``.

        Returns
        -------
        tuple of float or None
            ``(h_fold, g_min)``, the minimiser and minimum of
            ``g(h) = h + d phi(h)`` on ``h > 0``, or ``None`` when ``g`` is
            increasing (no fold; then slip+ exists iff ``w > d``).
        """
        d = _check_d(d)
        return self._fold(d)

    def slip_roots(self, w, d):
        """All slip+ roots ``h > 0`` of ``h + d phi(h) = w``.

        Parameters
        ----------
        w : float
            Load-line intercept ``v0 - v_free``.
        d : float
            Gap ``> 0``.

        Returns
        -------
        list of (float, bool)
            ``(h, stable)`` in increasing ``h``; slip- roots are
            ``-h`` for ``slip_roots(-w, d)``.
        """
        return self._slip_roots(_check_w(w), _check_d(d))

    # -- scalar internals (pure Python, used per time step) ------------------
    def _phi_s(self, h):
        if self.law == "coulomb":
            return 1.0
        r, vc = self.ratio, self.vc
        if self.law == "hyperbolic":
            return r + (1.0 - r) * vc / (vc + h)
        return r + (1.0 - r) * math.exp(-h / vc)

    def _fold(self, d):
        if not self.has_fold(d):
            return None
        r, vc = self.ratio, self.vc
        b = d * (1.0 - r)
        if self.law == "hyperbolic":
            s = math.sqrt(b * vc)
            return (s - vc, d * r - vc + 2.0 * s)
        hf = vc * math.log(b / vc)
        return (hf, hf + d * r + vc)

    def _residual(self, w, d):
        """``res(h) = g(h) - w`` written without cancellation near ``h = 0``, and ``res'``."""
        dw = d - w
        law = self.law
        if law == "coulomb":
            return (lambda h: dw + h), (lambda h: 1.0)
        r, vc = self.ratio, self.vc
        b = d * (1.0 - r)
        if law == "hyperbolic":
            # d (phi - 1) = -b h / (vc + h)
            def res(h):
                return dw + h - b * h / (vc + h)

            def dres(h):
                return 1.0 - b * vc / (vc + h) ** 2

            return res, dres

        # d (phi - 1) = b expm1(-h / vc)
        def res(h):
            return dw + h + b * math.expm1(-h / vc)

        def dres(h):
            return 1.0 - (b / vc) * math.exp(-h / vc)

        return res, dres

    def _guesses(self, w, d):
        """Closed-form estimates ``(h_small, h_large)`` of the two slip+ roots (may be junk)."""
        r, vc = self.ratio, self.vc
        if self.law == "hyperbolic":
            # (vc + h)(h + d r - w) + d (1 - r) vc = 0  <=>  h^2 + B h + C = 0
            B = vc + d * r - w
            C = vc * (d - w)
            fold = self._fold(d)
            if fold is not None:
                # discriminant factored through the fold: no cancellation near it
                s = math.sqrt(d * (1.0 - r) * vc)
                disc = (w - fold[1]) * (w - d * r + vc + 2.0 * s)
            else:
                disc = B * B - 4.0 * C
            if disc < 0.0:
                disc = 0.0
            sq = math.sqrt(disc)
            if B <= 0.0:
                big = 0.5 * (-B + sq)
                small = C / big if big != 0.0 else 0.0
            else:
                small = -0.5 * (B + sq)
                big = C / small if small != 0.0 else 0.0
            return small, big
        # exponential: h + b exp(-h/vc) = a,  h = a + vc W(z),  z = -(b/vc) exp(-a/vc)
        from scipy.special import lambertw

        a = w - d * r
        b = d * (1.0 - r)
        logmz = math.log(b / vc) - a / vc  # log(-z)
        if logmz > -1.0:  # z < -1/e: no real root; use the fold
            fold = self._fold(d)
            hf = fold[0] if fold is not None else 0.0
            return hf, hf
        z = -math.exp(logmz)
        w0 = float(lambertw(z, 0).real)
        wm1 = float(lambertw(z, -1).real) if z < 0.0 else -math.inf
        return a + vc * wm1, a + vc * w0

    def _slip_roots(self, w, d):
        """Scalar slip+ roots (no validation). See :meth:`slip_roots`.

        The stable root is the one :meth:`_stable_slip` returns (bit for bit,
        so that :func:`contact_solutions` and :func:`resolve_contact` agree).
        """
        h2 = self._stable_slip(w, d)
        if h2 is None:
            return []
        roots = [(h2, True)]
        fold = self._fold(d)
        if fold is None or not w < d:
            return roots
        hf, gmin = fold
        if w == gmin:
            return roots
        # unstable root on (0, h_fold): g decreasing there
        res, dres = self._residual(w, d)
        small = self._guesses(w, d)[0]
        h1 = _safeguarded(res, dres, 0.0, hf, small, False, _ftol(w, d))
        if not h1 > 0.0:
            h1 = (d - w) / max(-dres(0.0), _EPS)
        if h1 < h2:
            roots.insert(0, (h1, False))
        return roots

    def _stable_slip(self, w, d):
        """The stable slip+ root for ``w`` (or ``None``); only that root is computed."""
        if self.law == "coulomb" or self.ratio == 1.0:
            return w - d if w > d else None
        fold = self._fold(d)
        if fold is None:
            if not w > d:
                return None
            lo = max(w - d, 0.0)
        else:
            hf, gmin = fold
            if w < gmin:
                return None
            if w == gmin:
                return hf
            lo = max(hf, w - d, 0.0)
        hi = max(w - d * self.ratio, lo)
        res, dres = self._residual(w, d)
        if self.law == "hyperbolic":
            x0 = self._guesses(w, d)[1]
        else:
            # g is convex and increasing on [lo, hi] and res(hi) >= 0: Newton
            # from the right converges monotonically; near the fold (slow,
            # double root) start from Lambert W instead.
            x0 = hi
            if fold is not None and w - fold[1] < 1e-2 * (d - fold[1]):
                x0 = self._guesses(w, d)[1]
        h = _safeguarded(res, dres, lo, hi, x0, True, _ftol(w, d))
        if not h > 0.0:  # w - d below resolution: linearise at h = 0
            h = (w - d) / max(dres(0.0), _EPS)
        return h


def _check_d(d):
    return number(d, "d (load-line gap)", 0.0, math.inf, True, True)


def _check_w(w):
    return number(w, "w (load-line intercept v0 - v_free)")


def _number(spec, key, lo, hi, lo_open, hi_open):
    if key not in spec:
        raise ParameterError(f"friction[{key!r}] is required for law {spec['law']!r}")
    return number(spec[key], f"friction[{key!r}]", lo, hi, lo_open, hi_open)


def friction_law(spec="coulomb"):
    """Validate a friction spec and build its :class:`FrictionLaw`.

    Parameters
    ----------
    spec : str, mapping or FrictionLaw
        ``"coulomb"`` (the paper's law), or a mapping
        ``{"law": "hyperbolic" | "exponential", "ratio": r, "vc": vc}`` with
        ``0 <= r <= 1`` (``mu_d / mu_s``) and ``vc > 0`` finite; a mapping
        ``{"law": "coulomb"}`` is accepted too. Unknown keys are rejected.
        A :class:`FrictionLaw` is returned unchanged.

    Returns
    -------
    FrictionLaw

    Raises
    ------
    ParameterError
        Unknown law, unknown or missing key, value out of range.

    Examples
    --------
    >>> law = friction_law({"law": "hyperbolic", "ratio": 0.5, "vc": 0.05})
    >>> float(law.phi(0.05))
    0.75
    """
    if isinstance(spec, FrictionLaw):
        return spec
    if isinstance(spec, str):
        if spec == "coulomb":
            return FrictionLaw("coulomb")
        if spec in LAWS:
            raise ParameterError(f"friction {spec!r} needs a mapping {{'law': {spec!r}, 'ratio': r, 'vc': vc}}")
        raise ParameterError(f"friction law must be one of {LAWS}, got {spec!r}")
    if not isinstance(spec, Mapping):
        raise ParameterError(f"friction must be 'coulomb' or a mapping with key 'law', got {type(spec).__name__}")
    if "law" not in spec:
        raise ParameterError("friction['law'] is required (one of 'coulomb', 'hyperbolic', 'exponential')")
    law = spec["law"]
    if law not in LAWS:
        raise ParameterError(f"friction['law'] must be one of {LAWS}, got {law!r}")
    allowed = {"law"} if law == "coulomb" else {"law", "ratio", "vc"}
    extra = sorted(map(str, set(spec) - allowed))
    if extra:
        raise ParameterError(f"friction: unknown key(s) {extra} for law {law!r}; allowed {sorted(allowed)}")
    if law == "coulomb":
        return FrictionLaw("coulomb")
    r = _number(spec, "ratio", 0, 1, False, False)
    vc = _number(spec, "vc", 0, math.inf, True, True)
    return FrictionLaw(law, r, vc)


def phi(v, spec="coulomb"):
    """``phi(v)`` of the law given by ``spec`` (see :func:`friction_law`), vectorised."""
    return friction_law(spec).phi(v)


def dphi(v, spec="coulomb"):
    """``phi'(v)`` of the law given by ``spec`` (see :func:`friction_law`), vectorised."""
    return friction_law(spec).dphi(v)


# ---------------------------------------------------------------------------
# the contact problem


def contact_solutions(w, d, law="coulomb"):
    """All intersections of the load line ``h = w - d lambda`` with the friction graph.

    Parameters
    ----------
    w : float
        ``v0 - v_free``: the relative velocity that would hold at this instant
        with ``lambda = 0`` (see the module docstring).
    d : float
        Instantaneous gap ``> 0`` (``mu / 2`` for the lossless linear string).
    law : spec or FrictionLaw
        Friction law.

    Returns
    -------
    list of ContactSolution
        Sorted by increasing ``h``. Counts (with ``g_min`` the fold value):
        1 for every ``w`` without a fold (Coulomb always); with a fold
        3 for ``g_min < |w| < d``, 2 at ``|w| = d`` and at ``|w| = g_min``,
        1 otherwise.
    """
    law = friction_law(law)
    w = _check_w(w)
    d = _check_d(d)
    out = []
    for h, st in reversed(law._slip_roots(-w, d)):
        out.append(ContactSolution("slip-", -h, -law._phi_s(h), st))
    if -d <= w <= d:
        out.append(ContactSolution("stick", 0.0, w / d, True))
    for h, st in law._slip_roots(w, d):
        out.append(ContactSolution("slip+", h, law._phi_s(h), st))
    return out


def resolve_contact(w, d, law="coulomb", branch="stick"):
    """Solve the contact problem with the McIntyre-Woodhouse (MW) rule.

    Parameters
    ----------
    w : float
        ``v0 - v_free`` (relative velocity for ``lambda = 0``).
    d : float
        Gap ``> 0``.
    law : spec or FrictionLaw
        Friction law (pass a :class:`FrictionLaw` in loops: no re-validation).
    branch : {"stick", "slip+", "slip-"}
        Branch of the previous contact state. A string put on the bow from
        rest starts in ``"stick"``.

    Returns
    -------
    ContactState
        ``(h, lam, branch, jumped)``.

    Notes
    -----
    The current branch is kept while its stable root exists (stick:
    ``|w| <= d``; slip+: ``w >= g_min`` with a fold, ``w > d`` without).
    When it ceases, the state relaxes along the load line in the direction
    of motion and stops at the first solution met (see the module
    docstring): stick -> slip+ for ``w > d``, stick -> slip- for ``w < -d``;
    slip+ -> stick if ``|w| <= d``, else slip+ -> slip-; mirrored for slip-.
    The result is idempotent: calling again with the returned branch and the
    same ``w`` returns the same state.
    """
    if not isinstance(law, FrictionLaw):
        law = friction_law(law)
    if branch not in BRANCHES:
        raise ParameterError(f"branch must be one of {BRANCHES}, got {branch!r}")
    w = float(w)
    d = float(d)
    if not (d > 0.0 and math.isfinite(d)):
        raise ParameterError(f"d (load-line gap) must be a finite number > 0, got {d!r}")
    if not math.isfinite(w):
        raise ParameterError(f"w (load-line intercept v0 - v_free) must be a finite number, got {w!r}")
    fold = law.has_fold(d)
    if branch == "stick":
        if -d <= w <= d:
            return ContactState(0.0, w / d, "stick", False)
        sgn = 1.0 if w > 0.0 else -1.0
        h = law._stable_slip(sgn * w, d)
        return ContactState(sgn * h, sgn * law._phi_s(h), "slip+" if sgn > 0 else "slip-", fold)
    sgn = 1.0 if branch == "slip+" else -1.0
    h = law._stable_slip(sgn * w, d)
    if h is not None:
        return ContactState(sgn * h, sgn * law._phi_s(h), branch, False)
    if -d <= w <= d:
        return ContactState(0.0, w / d, "stick", fold)
    h = law._stable_slip(-sgn * w, d)
    return ContactState(-sgn * h, -sgn * law._phi_s(h), "slip-" if sgn > 0 else "slip+", True)
