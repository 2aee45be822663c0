"""One identification session: the scaling, the online statistics, the fit and the plan call.

Every path runs through :class:`IdentificationSession` - the identifier node, the planner
node, the epoch loop and experiments, ``input-design identify/plan`` on files and on bags - so
scaling and statistics cannot differ between them.

Coordinates.  Samples go in and plans come out in data units (SI).  Inside, the session
identifies in the normalised coordinates of a :class:`~input_design_ros.identification.scaling.Scaling`
(each signal minus its offset, divided by its range), frozen from the first ``min_samples``
samples (or from the whole first data set in the batch constructor) so objectives of later
epochs compare.  ``sigma2``, ``Gamma``, ``trace_gamma`` and ``rmse`` are in those normalised
units; ``A`` and ``B`` are given in data units acting on deviations from the offsets.

Offsets (``offset``): ``trim`` subtracts ``x_trim``/``u_trim`` (an aircraft about its trim),
``mean`` the mean of the first samples, ``min`` the smallest value of each signal (min-max
scaling to [0, 1], as the paper's reference code), ``none`` nothing; ``auto`` is ``trim`` when
``x_trim`` is known, else ``none``.

Models (``model``).  ``least_squares`` fits the full ``[A B]`` from O(d^2) statistics: right for
small states (an aircraft's n ~ 10; what the default ``auto`` picks up to 1000 states).  ``dmdc`` keeps a
:class:`~input_design_ros.identification.streaming_dmdc.StreamingDMDc` instead - a POD basis updated per sample and
the statistics in its reduced coordinates, O(n r) per sample and in memory - for fields
(n ~ 5e4).  Everything else is the same object and the same calls: ``estimate`` gives the
reduced model (``A`` (k, k), ``B`` (k, m), ``Gamma~``, ``sigma2``, ``tr Gamma~``) with its
``reduction`` (basis, reduced statistics), ``plan`` plans in the reduced coordinates and
``predict`` lifts back to full states.  A field is scaled by one number (its largest range), not
per value: per-pixel ranges would blow up the pixels that hardly move.  A ``dmdc`` session keeps
no raw samples (``data()`` is empty): k x n snapshots are what it exists to avoid.

Threads.  ``add`` and ``add_block`` may be called from one thread while another plans: a
planner takes a :meth:`snapshot` (a consistent copy of the statistics and the fit, O(d^2))
and solves from it; samples added meanwhile go into the next snapshot.  Every public method
holds the session's lock only for O(d^2) work.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from input_design_ros.design.bounds import about_start, within_envelope
from input_design_ros.design.planner import Plan, PlanSettings, plan_inputs
from input_design_ros.design.validity import QuadraticStats
from input_design_ros.identification.checks import DataError, check_finite, numerical_rank, split_snapshots
from input_design_ros.identification.least_squares import LeastSquaresFit
from input_design_ros.identification.scaling import Scaling
from input_design_ros.identification.statistics import SufficientStats
from input_design_ros.identification.streaming_dmdc import Reduction, StreamingDMDc
from input_design_ros.parameters import default

from .kept_samples import KeptSamples

OFFSETS = ("auto", "trim", "mean", "min", "none")
LEAST_SQUARES, DMDC, AUTO = "least_squares", "dmdc", "auto"
MODELS = (LEAST_SQUARES, DMDC)
# model: auto picks DMDc above this many states: least squares' O(d^2) per sample and d x d
# statistics are cheap for an aircraft and hopeless for a field.
AUTO_DMDC_STATES = 1000


def resolve_model(model: str, n: int) -> str:
    """``auto`` -> :data:`DMDC` for more than :data:`AUTO_DMDC_STATES` states, else :data:`LEAST_SQUARES`."""
    if model == AUTO:
        return DMDC if n > AUTO_DMDC_STATES else LEAST_SQUARES
    return model


@dataclass(frozen=True)
class SessionSettings:
    """The signals and how to identify them.  x_trim (n,) / u_trim (m,) data units or None;
    dt [s]; min_samples: samples before the first fit (the scaling is frozen from them);
    forgetting in (0, 1]; max_kept: samples kept for :meth:`IdentificationSession.data`;
    model: :data:`LEAST_SQUARES` or :data:`DMDC` with its ``dmdc_*`` settings, or :data:`AUTO`,
    resolved here by :func:`resolve_model` (see
    :class:`~input_design_ros.identification.streaming_dmdc.StreamingDMDc`); quadratic_stats: a least-squares session
    also keeps the statistics of the quadratic residual model
    (:class:`~input_design_ros.design.validity.QuadraticStats`, O((2d + 1)(n + d)^2) per sample) that
    plans with ``validity_model: quadratic`` need."""

    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    dt: float
    x_trim: np.ndarray | None = None
    u_trim: np.ndarray | None = None
    # The defaults are the parameter table's (test/test_parameters.py holds them together).
    offset: str = default("scaling.offset")
    min_samples: int = default("min_samples")
    forgetting: float = default("forgetting")
    max_kept: int = default("max_kept_samples")
    model: str = default("model")  # auto is resolved by the number of states (resolve_model)
    dmdc_energy: float = default("dmdc.energy")
    dmdc_max_rank: int = default("dmdc.max_rank")
    dmdc_grow_tol: float = default("dmdc.grow_tol")
    quadratic_stats: bool = default("validity_model") != "off"

    def __post_init__(self) -> None:
        n, m = len(self.state_names), len(self.control_names)
        if n == 0 or m == 0:
            raise ValueError("a session needs at least one state and one input name")
        object.__setattr__(self, "model", resolve_model(self.model, n))  # frozen: set once, here
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}, got {self.model!r}")
        if self.offset not in OFFSETS:
            raise ValueError(f"offset must be one of {', '.join(OFFSETS)}, got {self.offset!r}")
        if self.offset == "trim" and self.x_trim is None:
            raise ValueError("scaling.offset: trim needs x_trim (from the params file or the vehicle's "
                             "plant_info); use scaling.offset: mean for a vehicle without a known trim")
        for name, v, size in (("x_trim", self.x_trim, n), ("u_trim", self.u_trim, m)):
            if v is not None and np.size(v) != size:
                raise ValueError(f"{name} has {np.size(v)} values for {size} signals")

    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def m(self) -> int:
        return len(self.control_names)

    def scaling(self, X: np.ndarray, U: np.ndarray, Xn: np.ndarray) -> Scaling:
        """The scaling from samples X (n, k), U (m, k), Xn (n, k) in data units: ranges over
        every state seen (X and X'), offsets per :attr:`offset`."""
        offset = self.offset
        if offset == "auto":
            offset = "trim" if self.x_trim is not None else "none"
        states = np.hstack([X, Xn])
        if offset == "mean":
            xo, uo = X.mean(axis=1), U.mean(axis=1)
        elif offset == "min":
            xo, uo = states.min(axis=1), U.min(axis=1)
        elif offset == "trim":
            xo = np.asarray(self.x_trim, float)
            uo = np.zeros(self.m) if self.u_trim is None else np.asarray(self.u_trim, float)
        else:
            xo, uo = np.zeros(self.n), np.zeros(self.m)
        sc = Scaling.from_data(states, U, x_offset=xo, u_offset=uo)
        if self.model == DMDC:  # one scale for the whole field (see the module docstring)
            sc = dataclasses.replace(sc, x_scale=np.full(self.n, float(np.max(sc.x_scale))))
        return sc


@dataclass(frozen=True)
class Estimate:
    """The current model, built once per version.

    fit: the least-squares fit in normalised coordinates (the one the planner uses);
    A (n, n), B (n, m): data units, acting on deviations from ``scaling``'s offsets;
    rank of the normalised ``Z Z^T``; samples (effective count with forgetting);
    last_stamp_ns: stamp of the newest sample's state (None when unstamped).
    reduction: for a ``dmdc`` session, the reduced model; ``A`` (k, k) then acts on the reduced
    coordinates ``x~ = reduction.basis.project(scaling.x(x))`` and ``B`` (k, m) on inputs in data
    units (deviations from the offset).
    """

    fit: LeastSquaresFit
    A: np.ndarray
    B: np.ndarray
    scaling: Scaling
    rank: int
    samples: float
    last_stamp_ns: int | None
    version: int
    reduction: Reduction | None = None

    @property
    def sigma2(self) -> float:
        return self.fit.sigma2

    @property
    def trace_gamma(self) -> float:
        return self.fit.trace_gamma

    @property
    def trace_cov(self) -> float:
        return self.fit.trace_cov

    @property
    def rmse(self) -> float:
        return self.fit.rmse

    @property
    def theta(self) -> np.ndarray:
        """[A B] (n, n + m), data units."""
        return np.hstack([self.A, self.B])

    def summary(self) -> dict:
        """The JSON every path prints (``identify --json``, bags, the identifier's save)."""
        out = self.fit.summary()
        out.update(A=self.A.tolist(), B=self.B.tolist(), rank=self.rank, scaling=self.scaling.to_dict(),
                   units="A, B in data units on deviations from the scaling offsets; sigma2, trace_gamma, "
                         "trace_cov, rmse in normalised units (each signal / its range)")
        return out


@dataclass(frozen=True)
class Snapshot:
    """A consistent copy for planning on another thread: statistics (normalised), estimate,
    the envelope (lo, hi) (n,) of the states seen, data units (None before any sample), and the
    quadratic residual statistics (None unless the session keeps them)."""

    stats: SufficientStats
    estimate: Estimate
    envelope: tuple[np.ndarray, np.ndarray] | None = None
    quadratic: QuadraticStats | None = None


class IdentificationSession:
    """Scaling + statistics + fit + plan for one vehicle (see the module docstring)."""

    def __init__(self, settings: SessionSettings, scaling: Scaling | None = None):
        self.settings = settings
        self._lock = threading.RLock()
        self._fixed_scaling = scaling
        self.reset()

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def from_data(cls, X: np.ndarray, U: np.ndarray, settings: SessionSettings,
                  Xnext: np.ndarray | None = None, scaling: Scaling | None = None) -> IdentificationSession:
        """A session over a first data set (shapes as :func:`~input_design_ros.identification.checks.split_snapshots`):
        the scaling comes from all of it (``min_samples`` does not apply)."""
        X, U, Xn = split_snapshots(X, U, Xnext)
        check_finite("X", np.hstack([X, Xn]), settings.state_names)
        check_finite("U", U, settings.control_names)
        session = cls(settings, scaling if scaling is not None else settings.scaling(X, U, Xn))
        session.add_block(X, U, Xn)
        return session

    def reset(self) -> None:
        """Forget every sample (and the scaling, unless it was given)."""
        with self._lock:
            s = self.settings
            self._scaling = self._fixed_scaling
            self._stats: SufficientStats | None = None
            self._buffer: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
            self._keeps = bool(s.max_kept) and s.model == LEAST_SQUARES
            # only least-squares plans use the envelope; a field's would cost 2n per sample for nothing
            self._tracks_envelope = s.model == LEAST_SQUARES
            self._kept = KeptSamples(2 * s.n + s.m, s.max_kept)
            self._version = 0
            self._estimate: Estimate | None = None
            self._error: str | None = None
            self._last_stamp: int | None = None
            self._lo: np.ndarray | None = None
            self._hi: np.ndarray | None = None
            self._quad: QuadraticStats | None = None
            if self._scaling is not None:
                self._stats = self._new_stats()

    def _new_stats(self) -> SufficientStats | StreamingDMDc:
        s = self.settings
        if s.quadratic_stats and s.model == LEAST_SQUARES:
            self._quad = QuadraticStats(s.n, s.m, s.forgetting)
        if s.model == DMDC:
            return StreamingDMDc(s.n, s.m, s.dmdc_energy, s.dmdc_max_rank, s.dmdc_grow_tol, s.forgetting,
                                 s.control_names)
        return SufficientStats(s.n, s.m, s.forgetting, s.state_names, s.control_names)

    # -- data --------------------------------------------------------------------------------
    def add(self, x: np.ndarray, u: np.ndarray, x_next: np.ndarray, stamp_ns: int | None = None) -> None:
        """One sample: x (n,), u (m,) held to the next state, x_next (n,); data units.
        Raises :class:`DataError` for NaN/inf or wrong sizes (nothing is added then)."""
        x = np.asarray(x, float).reshape(-1)
        u = np.asarray(u, float).reshape(-1)
        xn = np.asarray(x_next, float).reshape(-1)
        s = self.settings
        if x.size != s.n or u.size != s.m or xn.size != s.n:
            raise DataError(f"sample sizes x={x.size}, u={u.size}, x'={xn.size}; expected n={s.n}, m={s.m}")
        check_finite("sample x", x, s.state_names)
        check_finite("sample u", u, s.control_names)
        check_finite("sample x'", xn, s.state_names)
        with self._lock:
            if self._tracks_envelope:
                self._widen(x, x)
                self._widen(xn, xn)
            if self._keeps:
                self._kept.append(stamp_ns, np.concatenate((x, u, xn)))
            self._last_stamp = stamp_ns if stamp_ns is not None else self._last_stamp
            self._version += 1
            if self._stats is None:
                self._buffer.append((x, u, xn))
                if len(self._buffer) >= s.min_samples:
                    self._freeze()
                return
            sc = self._scaling
            xs, us, xns = sc.x(x), sc.u(u), sc.x(xn)
            self._stats._accumulate(xs, us, xns)  # checked above, in data units
            if self._quad is not None:
                self._quad.add_block(xs[:, None], us[:, None], xns[:, None])

    def add_block(self, X: np.ndarray, U: np.ndarray, Xnext: np.ndarray | None = None,
                  stamps_ns: Sequence[int] | None = None) -> None:
        """k samples at once (shapes as :func:`~input_design_ros.identification.checks.split_snapshots`),
        oldest first; equivalent to k calls of :meth:`add`."""
        X, U, Xn = split_snapshots(X, U, Xnext)
        s = self.settings
        if X.shape[0] != s.n or U.shape[0] != s.m:
            raise DataError(f"block has n={X.shape[0]}, m={U.shape[0]}; expected n={s.n}, m={s.m}")
        check_finite("X", np.hstack([X, Xn]), s.state_names)
        check_finite("U", U, s.control_names)
        stamps = [None] * X.shape[1] if stamps_ns is None else [int(t) for t in stamps_ns]
        with self._lock:
            start = 0
            while self._stats is None and start < X.shape[1]:  # still collecting for the scaling
                self.add(X[:, start], U[:, start], Xn[:, start], stamps[start])
                start += 1
            if start == X.shape[1]:
                return
            X, U, Xn = X[:, start:], U[:, start:], Xn[:, start:]
            if self._tracks_envelope:
                self._widen(np.minimum(X.min(axis=1), Xn.min(axis=1)), np.maximum(X.max(axis=1), Xn.max(axis=1)))
            if self._keeps:
                for stamp, row in zip(stamps[start:], np.vstack((X, U, Xn)).T):
                    self._kept.append(stamp, row)
            if stamps[-1] is not None:
                self._last_stamp = stamps[-1]
            self._add_scaled_block(X, U, Xn)
            self._version += 1

    def _widen(self, lo: np.ndarray, hi: np.ndarray) -> None:
        if self._lo is None:
            self._lo, self._hi = lo.copy(), hi.copy()
        else:  # in place: this runs on every sample
            np.minimum(self._lo, lo, out=self._lo)
            np.maximum(self._hi, hi, out=self._hi)

    def _freeze(self) -> None:
        X, U, Xn = (np.array(a).T for a in zip(*self._buffer))
        self._scaling = self.settings.scaling(X, U, Xn)
        self._stats = self._new_stats()
        self._add_scaled_block(X, U, Xn)
        self._buffer = []

    def _add_scaled_block(self, X: np.ndarray, U: np.ndarray, Xn: np.ndarray) -> None:
        """A checked block, data units, into the statistics (and the quadratic ones) scaled."""
        sc = self._scaling
        Xs, Us, Xns = sc.x(X), sc.u(U), sc.x(Xn)
        self._stats.add_block(Xs, Us, Xns)
        if self._quad is not None:
            self._quad.add_block(Xs, Us, Xns)

    # -- results -----------------------------------------------------------------------------
    @property
    def samples(self) -> float:
        with self._lock:
            return len(self._buffer) if self._stats is None else self._stats.count

    @property
    def scaling(self) -> Scaling | None:
        return self._scaling

    @property
    def version(self) -> int:
        return self._version

    def estimate(self) -> Estimate:
        """The fit of every sample so far; :class:`DataError` saying why when there is none
        (too few samples, the scaling not frozen yet, rank-deficient or constant signals)."""
        with self._lock:
            if self._estimate is not None and self._estimate.version == self._version:
                return self._estimate
            if self._stats is None:
                raise DataError(f"collecting: {len(self._buffer)} of {self.settings.min_samples} samples "
                                f"before the first fit")
            stats = self._stats
            sc = self._scaling
            if isinstance(stats, StreamingDMDc):
                red = stats.reduction()
                fit, reduced = red.fit, red.stats
                A, B = fit.A, fit.B / sc.u_scale[None, :]
            else:
                red, reduced = None, stats
                fit = stats.fit()
                A, B = sc.model_to_data(fit.A, fit.B)
            self._estimate = Estimate(fit, A, B, sc, numerical_rank(reduced.ZZ), stats.count,
                                      self._last_stamp, self._version, red)
            return self._estimate

    def try_estimate(self) -> tuple[Estimate | None, str]:
        """(estimate, "") or (None, why not) - for callers that report rather than raise."""
        try:
            return self.estimate(), ""
        except DataError as exc:
            return None, str(exc)

    def rank(self) -> int:
        """Numerical rank of the normalised ``Z Z^T`` (0 before the scaling is frozen)."""
        with self._lock:
            return 0 if self._stats is None else numerical_rank(self._stats.ZZ)

    def envelope(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lo, hi) (n,): the smallest and largest value of each state seen since the last
        reset (x and x' of every sample), data units; None before the first sample (and for a
        ``dmdc`` session, whose plans have no per-value state bounds)."""
        with self._lock:
            return None if self._lo is None else (self._lo.copy(), self._hi.copy())

    def snapshot(self) -> Snapshot:
        """Statistics, estimate and envelope as of now, safe to plan from on another thread."""
        with self._lock:
            return Snapshot(self._stats.copy() if self._stats is not None else None, self.estimate(),
                            self.envelope(), self._quad.copy() if self._quad is not None else None)

    def plan(self, method: str, settings: PlanSettings, x0: np.ndarray, u_prev: np.ndarray,
             warm_start: np.ndarray | None = None, snapshot: Snapshot | None = None,
             ahead: tuple[np.ndarray, np.ndarray] | None = None) -> Plan:
        """The next ``settings.horizon_steps`` inputs from state x0 (n,) after input u_prev (m,),
        data units (see :func:`~input_design_ros.design.planner.plan_inputs`).  With
        ``settings.x_envelope`` the state bounds also keep to the envelope of the states seen; bounds
        relative to the start (``u_amplitude``, ``x_bounds_from_start``) are resolved here, and
        with ``settings.validity_model`` the session's quadratic statistics give the planner its
        sigma^2 predictor.

        ``ahead`` (X (n, k), U (m, k), data units): samples that will arrive before the plan starts
        (the epoch in flight, as predicted), counted in the information the plan builds on and,
        with a sigma^2 predictor, in the residual it expects, so its design and its predicted tr
        Gamma are those after them too.

        A ``dmdc`` session plans in the reduced coordinates: the plan's ``x`` is then (H+1, k)
        reduced states, and state bounds and trim returns (per field value) do not apply (nor
        does ``ahead``)."""
        snap = snapshot if snapshot is not None else self.snapshot()
        est = snap.estimate
        settings = about_start(settings, x0, u_prev)
        red = est.reduction
        if red is None:
            if settings.x_envelope and snap.envelope is not None:
                settings = within_envelope(settings, *snap.envelope)
            model = None
            if settings.validity_model != "off" and snap.quadratic is not None:
                model = snap.quadratic.model(snap.stats, settings.validity_significance)
                if model is not None and settings.validity_buildup and snap.envelope is not None:
                    sc = est.scaling
                    model = dataclasses.replace(model, seen=np.vstack([sc.x(snap.envelope[0]), sc.x(snap.envelope[1])]),
                                                buildup=settings.validity_buildup)
            W_past = snap.stats.ZZ
            if ahead is not None:
                Xa, Ua = est.scaling.x(ahead[0]), est.scaling.u(ahead[1])
                W_past = snap.stats.information_after(Xa, Ua)
                if model is not None:  # the epoch in flight's residual too
                    model = model.after(np.vstack([Xa, Ua]))
            return plan_inputs(method, est.fit, W_past, est.scaling, x0, u_prev, settings,
                               warm_start=warm_start, sigma2_model=model)
        sc, k = est.scaling, red.basis.k
        reduced = Scaling(np.zeros(k), np.ones(k), sc.u_offset, sc.u_scale)
        unbounded = dataclasses.replace(settings, x_min=None, x_max=None, x_trim=None, trim_return=(),
                                        trim_return_tol=0.0)
        z0 = red.basis.project(sc.x(np.asarray(x0, float)))
        return plan_inputs(method, est.fit, red.stats.ZZ, reduced, z0, u_prev, unbounded, warm_start=warm_start)

    def plan_state_names(self, plan: Plan) -> tuple[str, ...]:
        """Names of a plan's predicted states: the signals, or ``mode0..`` for reduced coordinates."""
        k = np.shape(plan.x)[1]
        return self.settings.state_names if k == self.settings.n else tuple(f"mode{i}" for i in range(k))

    def predict(self, x0: np.ndarray, u_seq: np.ndarray, estimate: Estimate | None = None) -> np.ndarray:
        """States (H+1, n) from x0 (n,) under inputs u_seq (H, m) by the current model, data units."""
        est = estimate if estimate is not None else self.estimate()
        sc = est.scaling
        A, B = est.fit.A, est.fit.B
        x = sc.x(np.asarray(x0, float))
        red = est.reduction
        if red is not None:
            x = red.basis.project(x)
        out = [x]
        for u in np.asarray(u_seq, float).reshape(-1, self.settings.m):
            x = A @ x + B @ sc.u(u)
            out.append(x)
        states = np.array(out).T
        return sc.x_data(states if red is None else red.basis.lift(states)).T

    def data(self) -> dict[str, np.ndarray]:
        """The kept samples in data units: X, U, Xnext (n|m, k) and stamps_ns (k,) (-1 unstamped)."""
        with self._lock:
            stamps, rows = self._kept.arrays()
        n, m = self.settings.n, self.settings.m
        return {"X": rows[:, :n].T.copy(), "U": rows[:, n:n + m].T.copy(), "Xnext": rows[:, n + m:].T.copy(),
                "stamps_ns": stamps}
