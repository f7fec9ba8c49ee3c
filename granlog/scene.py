"""The scene: the full description of a run (model, initial state, times, solver, outputs).

A :class:`Scene` is validated when it is made, so that bad input raises a
:class:`~granlog.SceneError` naming the field, its value and the allowed range
before any work starts. Scenes are immutable (frozen dataclasses: make a changed copy
with :meth:`Scene.replace`) and round-trip exactly through TOML. The fields, their
defaults and ranges are listed once, in :mod:`granlog.fields`.

A scene with a ``sweep`` table is a grid of member scenes (:mod:`granlog.grid`); they
are built and validated once, when the scene is made (:attr:`Scene.members`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar, Self

import numpy as np
import numpy.typing as npt
import tomli_w

from . import scenes
from ._checks import check_int, check_real
from .errors import SceneError
from .fields import (
    FIELDS_BY_NAME,
    GAMMA_RANGE,
    L_LIMIT,
    MASS_MIN,
    ORIGINS,
    SCHEDULE_KEYS,
    SCHEDULE_LIMIT,
    SEEDS_LIMIT,
    SOLVERS,
    T_LIMIT,
    VALUES_LIMIT,
)
from .grid import format_values, grid_points, sweep_lists
from .mobility import stability_bound
from .outputs import write_text

__all__ = [
    "Scene", "SceneError", "Member", "SOLVERS", "ORIGINS", "log_times", "T_LIMIT", "L_LIMIT",
    "GAMMA_RANGE", "VALUES_LIMIT", "MASS_MIN",
]


def log_times(t_max: float, n_times: int, *, integer: bool = True) -> npt.NDArray[np.float64]:
    """Default output times: 0, then ``n_times`` log-spaced times from 1 to ``t_max``.

    The axis is strictly increasing and ends at ``t_max`` exactly. With
    ``integer=True`` (the map counts whole steps) the times are rounded to integers;
    repeated values are dropped, so the result may hold fewer than ``n_times + 1``
    entries at small ``t_max``.
    """
    t = np.logspace(0.0, math.log10(t_max), n_times) if t_max >= 1 else np.array([t_max])
    t[-1] = t_max  # 10**log10(t_max) can miss t_max by an ulp: the axis ends at t_max
    t = np.unique(np.round(t) if integer else t)
    return np.concatenate([[0.0], t]).astype(np.float64)


@dataclass(frozen=True)
class Member:
    """One point of a sweep grid: its index, position, swept values and scene.

    ``scene`` is the member scene (all seeds, no sweep), or None when the member is
    above the stability bound of the map and is recorded failed without running;
    ``reason`` then says why.
    """

    index: int
    position: tuple[int, ...]
    values: dict[str, Any]
    scene: Scene | None
    reason: str = ""


@dataclass(frozen=True, eq=False)
class Scene:
    """Full description of a granlog run.

    Parameters
    ----------
    L : int
        Number of lattice sites (z = 1..L), L >= 2.
    gamma : float
        Tapping parameter gamma > 0 of the mobility.
    D : float
        Rate constant D > 0 (the map's step is D times the flux difference).
    mobility : {"exponential", "fermi"}
        Mobility law: Eq. (5) or the Fermi-like law of the Discussion.
    initial : "uniform" or array_like
        ``"uniform"``: for seed s, ``numpy.random.default_rng(s).uniform(low, high, L)``;
        or an explicit array of shape (L,) (every seed) or (n_seeds, L).
    low, high : float
        Bounds of the uniform initial densities, 0 <= low <= high <= 1.
    seeds : int or list of int
        A count n (seeds 0..n-1) or an explicit list of non-negative integers.
    t_max : float
        Last output time (model time, counted from the origin).
    n_times : int
        Number of log-spaced output times between 1 and t_max (0 is added).
    times : list of float, optional
        Explicit output times (non-negative, strictly increasing); overrides
        t_max / n_times.
    origin : {"start", "gap"}
        Time origin: the initial state, or per seed the first step at which the
        interface gap rises to ``gap_threshold`` from below (the paper's choice).
    gap_threshold : float
        Gap that starts the clock when origin = "gap", in (0, 1]. Default 0.8.
    interface_threshold : float
        A site is occupied when rho > interface_threshold (in (0, 0.1)); the interface
        is the top-most occupied site. Default 1e-6.
    origin_max : float
        Largest number of steps (map) or model time (ode) searched for the gap origin.
    solver : {"map", "ode", "meanfield", "asymptotic", "hybrid", "auto"}
        Which level of the model to solve (see docs/solvers.md); ``"hybrid"``: the map
        until ``t_switch``, then the lattice equation Eq. (9) from the map's state.
    rtol, atol : float
        Error tolerances of the adaptive solvers, in (0, 0.1).
    profiles : bool
        Store rho(seed, time, z) at every output time (off by default).
    check : bool
        Enforce the stability bound D <= min(1/m(0), 1/M(gamma)) of the map (default).
        With ``check=False`` a run that leaves [0, 1] stops with seed, step and site.
    meanfield_prefactor : float
        Prefactor k of the mean-field equation B da/dt = k D a^2 m(...) (Eq. (23) has 1).
    target_error : float
        Error target in ``density`` for ``solver = "auto"``.
    target_reference : {"ode", "map"}
        What ``target_error`` is measured against: Eq. (9) (default) or the map Eq. (10)
        (then ``auto`` runs the hybrid, or the map itself).
    start_from : str, optional
        Path of an archive whose last state (``rho_last``) is the initial state.
    name : str
        Free label.
    sweep : dict
        Lists of values of sweepable fields (the sweep grid, see docs/sweeps.md).
    schedule : list of dict, optional
        Changes of gamma and D during the run: entries ``{"t": ..., "gamma": ...,
        "D": ...}`` (``t`` and one or both of ``gamma``, ``D``), the values in force from
        absolute model time ``t`` on (counted from the initial state, also with
        origin = "gap"; strictly increasing, integers for the map); before the first
        entry the scene's own ``gamma`` and ``D`` hold. In TOML an array of tables
        (``[[schedule]]``). See docs/scenes.md and docs/protocols.md.
    t_switch : float
        ``solver = "hybrid"``: the output-axis time (from the origin; the absolute time
        label when continuing an archive) up to which the exact map runs; the lattice
        equation goes on from the map's state there. An integer (the map's clock).
    """

    L: int = 1024
    gamma: float = 1.0
    D: float = 1.0
    mobility: str = "exponential"
    initial: Any = "uniform"
    low: float = 0.0
    high: float = 1.0
    seeds: Any = 1
    t_max: float = 1e6
    n_times: int = 50
    times: Any = None
    origin: str = "start"
    gap_threshold: float = 0.8
    interface_threshold: float = 1e-6
    origin_max: float = 1e8
    solver: str = "map"
    rtol: float = 1e-8
    atol: float = 1e-12
    profiles: bool = False
    check: bool = True
    meanfield_prefactor: float = 1.0
    target_error: float = 1e-6
    start_from: Any = None
    name: str = ""
    sweep: dict[str, Any] = field(default_factory=dict)
    schedule: Any = None
    t_switch: float = 10000.0
    target_reference: str = "ode"

    def __post_init__(self) -> None:
        self._validate()

    def _set(self, name: str, value: Any) -> None:
        # the scene is frozen; validation stores the normalised values once, here
        object.__setattr__(self, name, value)

    # ------------------------------------------------------------------ validation
    def validate(self) -> None:
        """Check every field again (a scene is validated when made; it cannot change)."""
        self._validate()

    def _validate(self) -> None:
        """Check every field; raise :class:`SceneError` naming field, value and range."""
        spec = FIELDS_BY_NAME
        for name in ("L", "gamma"):
            self._set(name, spec[name].check(getattr(self, name)))
        if not GAMMA_RANGE[0] <= self.gamma <= GAMMA_RANGE[1]:
            raise SceneError(
                f"gamma = {self.gamma!r} is out of range: allowed > 0 and within "
                f"[{GAMMA_RANGE[0]:g}, {GAMMA_RANGE[1]:g}] (beyond, 1/gamma or "
                "(alpha - 1)/gamma overflow float64)"
            )
        for name in ("D", "mobility", "low", "high"):
            self._set(name, spec[name].check(getattr(self, name)))
        if self.low > self.high:
            raise SceneError(f"low = {self.low} > high = {self.high}: need 0 <= low <= high <= 1")
        self._check_seeds()
        self._check_initial()
        for name in ("t_max", "n_times"):
            self._set(name, spec[name].check(getattr(self, name)))
        if self.times is not None:
            self._check_times()
        for name in ("origin", "gap_threshold", "interface_threshold", "origin_max", "solver",
                     "rtol", "atol", "profiles", "check"):
            self._set(name, spec[name].check(getattr(self, name)))
        self._check_size()
        for name in ("meanfield_prefactor", "target_error", "t_switch", "target_reference"):
            self._set(name, spec[name].check(getattr(self, name)))
        if self.t_switch != round(self.t_switch):
            raise SceneError(
                f"t_switch = {self.t_switch!r}: the hybrid's map counts whole steps, so "
                f"t_switch must be an integer in [0, {T_LIMIT:g}]")
        if self.start_from is not None and not isinstance(self.start_from, str | Path):
            raise SceneError(f"start_from = {self.start_from!r} is not a path")
        if self.start_from is not None:
            self._set("start_from", str(self.start_from))
        if not isinstance(self.name, str):
            raise SceneError(f"name = {self.name!r} is not a string")
        if not isinstance(self.sweep, dict):
            raise SceneError(f"sweep = {self.sweep!r} is not a table of lists")
        self._check_schedule()
        self._check_sweep()
        # with gamma, D or mobility swept, the bound is checked per member (_check_sweep)
        if self.check and self.map_clock and not {"gamma", "D", "mobility"} & set(self.sweep):
            bound = stability_bound(self.gamma, self.mobility)
            if self.D > bound:  # the accepted set is the guaranteed set: no slack
                raise SceneError(
                    f"D = {self.D!r} is above the stability bound of the map for "
                    f"gamma = {self.gamma!r} ({self.mobility} mobility): allowed 0 < D <= "
                    f"{bound:.6g} (= min(1/m(0), 1/M(gamma)), docs/model.md); pass check = false "
                    "to run past it"
                )
        if (self.map_clock and self.times is None and self.t_max != round(self.t_max)
                and (self.solver != "hybrid" or self.t_max <= self.t_switch)):
            raise SceneError(
                f"t_max = {self.t_max!r}: the map counts whole steps, so t_max must be an "
                f"integer >= 1{self._clock_why()}"
            )
        if self.solver == "asymptotic":
            limit = _ASYMPTOTIC_INV_GAMMA[self.mobility]
            if 1.0 / self.gamma > limit:
                raise SceneError(
                    f"gamma = {self.gamma!r} is too small for solver = 'asymptotic' with the "
                    f"{self.mobility} law: Eq. (30) needs e^(1/gamma) in float64, allowed "
                    f"gamma >= {1.0 / limit:.3g}; use solver = 'meanfield' or 'ode'"
                )
        if self.map_clock and self.times is not None:
            on_map = (self.times <= self.t_switch if self.solver == "hybrid"
                      else np.ones(self.times.shape, bool))
            bad = on_map & (self.times != np.round(self.times))
            if np.any(bad):
                raise SceneError(
                    f"times = {self.times_list()!r}: the map counts whole steps, so times "
                    f"must be integers{self._clock_why()} (first not: "
                    f"{float(self.times[bad][0])!r})"
                )
        if self.profiles and self.solver in ("meanfield", "asymptotic"):
            raise SceneError(
                f"profiles = true with solver = {self.solver!r}: that solver has no "
                "profiles rho(z); use solver = 'map' or 'ode'"
            )

    def _check_schedule(self) -> None:
        """Normalise ``schedule`` to a list of ``{t, gamma?, D?}`` dicts of floats (or None).

        Every error names the entry, the key, the value and the allowed range.
        """
        raw = self.schedule
        if raw is None:
            return
        hint = ("a list of entries {t, gamma and/or D} (in TOML: [[schedule]] tables with "
                "t = ... and gamma = ... and/or D = ...)")
        if isinstance(raw, dict | str | bytes) or not isinstance(raw, list | tuple):
            raise SceneError(f"schedule = {raw!r} is not {hint}")
        if len(raw) == 0:
            self._set("schedule", None)
            return
        if len(raw) > SCHEDULE_LIMIT:
            raise SceneError(f"schedule has {len(raw)} entries: allowed at most "
                             f"{SCHEDULE_LIMIT}")
        keys = ", ".join(SCHEDULE_KEYS)
        out: list[dict[str, float]] = []
        for i, entry in enumerate(raw):
            where = f"schedule[{i}]"
            if not isinstance(entry, dict):
                raise SceneError(f"{where} = {entry!r} is not a table: each entry of the "
                                 f"schedule is {{t, gamma and/or D}} (keys {keys})")
            unknown = sorted(str(k) for k in entry if k not in SCHEDULE_KEYS)
            if unknown:
                raise SceneError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
                                 f"allowed keys are {keys} (case matters: D, not d)")
            if "t" not in entry:
                raise SceneError(f"{where} = {entry!r} has no t: each entry needs t (the "
                                 "absolute model time from which its values hold) and gamma "
                                 "and/or D")
            t = check_real(f"{where}.t", entry["t"], lo=0.0, hi=T_LIMIT)
            if "gamma" not in entry and "D" not in entry:
                raise SceneError(f"{where} (t = {t!r}) sets neither gamma nor D: give one "
                                 "or both")
            if self.map_clock and t != round(t):
                raise SceneError(
                    f"{where}.t = {t!r}: the map counts whole steps, so breakpoints must be "
                    f"integers >= 0{self._clock_why()} (or use solver = 'ode' or "
                    "'meanfield')")
            if out and t <= out[-1]["t"]:
                raise SceneError(
                    f"{where}.t = {t!r} is not after schedule[{i - 1}].t = {out[-1]['t']!r}: "
                    f"allowed t > {out[-1]['t']!r} (entries strictly increasing in t)")
            norm = {"t": t}
            if "gamma" in entry:
                g = check_real(f"{where}.gamma", entry["gamma"], lo=0.0, lo_open=True)
                if not GAMMA_RANGE[0] <= g <= GAMMA_RANGE[1]:
                    raise SceneError(
                        f"{where}.gamma = {g!r} is out of range: allowed > 0 and within "
                        f"[{GAMMA_RANGE[0]:g}, {GAMMA_RANGE[1]:g}]")
                norm["gamma"] = g
            if "D" in entry:
                norm["D"] = check_real(f"{where}.D", entry["D"], lo=0.0, lo_open=True)
            out.append(norm)
        if self.solver == "asymptotic":
            raise SceneError(
                "schedule with solver = 'asymptotic': Eq. (30) is the late-time law of one "
                "constant gamma and D and has no meaning under a schedule; use solver = "
                "'meanfield' (its closed form restarted at each breakpoint), 'ode' or 'map'")
        self._set("schedule", out)
        # the segments' bound, like the scene's own (per member when gamma, D or the law
        # are swept: a member above it is kept as a member that does not run)
        if self.check and self.map_clock and not {"gamma", "D", "mobility"} & set(
                self.sweep):
            gamma, D = self.gamma, self.D
            for i, e in enumerate(out):
                gamma, D = e.get("gamma", gamma), e.get("D", D)
                bound = stability_bound(gamma, self.mobility)
                if D > bound:
                    raise SceneError(
                        f"schedule[{i}]: D = {D!r} in force from t = {e['t']!r} with gamma = "
                        f"{gamma!r} is above the stability bound of the map "
                        f"({self.mobility} mobility): allowed 0 < D <= {bound:.6g} (= "
                        "min(1/m(0), 1/M(gamma)), docs/model.md); lower D in that entry or "
                        "pass check = false to run past it")

    @property
    def map_clock(self) -> bool:
        """Whether the map Eq. (10) runs (map, hybrid, or auto measured against the map).

        Such a scene counts whole steps (integer times and breakpoints) and, with
        ``check = true``, is held to the map's stability bound.
        """
        solver = getattr(self, "solver", "map")
        return solver in ("map", "hybrid") or (
            solver == "auto" and getattr(self, "target_reference", "ode") == "map")

    def _clock_why(self) -> str:
        """Why a scene counts whole steps, when it is not the plain map (for messages)."""
        if self.solver == "hybrid":
            return f" (solver = 'hybrid' runs the map until t_switch = {self.t_switch:g})"
        if self.solver == "auto":
            return " (solver = 'auto' with target_reference = 'map' may run the map)"
        return ""

    def _check_sweep(self) -> None:
        """Build and validate every member of the sweep grid, once (see :attr:`members`).

        A member that is invalid is an input error (SceneError naming the member), with
        one exception: a member above the stability bound of the map (``check = true``)
        is a valid question with a known answer, so it is kept as a member that will not
        run (``scene = None`` and the bound's message as ``reason``).
        """
        lists = sweep_lists(self.sweep, start_from=self.start_from,
                            explicit_initial=not isinstance(self.initial, str))
        if not lists:
            self._set("sweep", {})
            self._set("_members", None)
            return
        base = {f.name: getattr(self, f.name) for f in fields(self)}
        base["sweep"] = {}
        members: list[Member] = []
        for point in grid_points(lists):
            reason = ""
            try:
                member: Scene | None = Scene(**{**base, **point.values})
            except SceneError as exc:
                if not self.check:
                    raise SceneError(
                        f"sweep member ({format_values(point.values)}): {exc}") from None
                try:  # is it only the stability bound?
                    Scene(**{**base, **point.values, "check": False})
                except SceneError as exc2:
                    raise SceneError(
                        f"sweep member ({format_values(point.values)}): {exc2}") from None
                reason = f"not run: {exc}"
                member = None
            members.append(Member(point.index, point.position, point.values, member, reason))
        # the coordinates as the scene normalises them (floats for gamma, ...)
        coords: dict[str, list[Any]] = {}
        for d, raw in lists.items():
            vals: list[Any] = []
            for v in raw:
                try:
                    vals.append(getattr(Scene(**{**base, d: v, "check": False}), d))
                except SceneError:  # valid only with other swept values (low / high)
                    m = next(m for m in members if m.values[d] == v)
                    s = m.scene or Scene(**{**base, **m.values, "check": False})
                    vals.append(getattr(s, d))
            if len(set(vals)) != len(vals):
                raise SceneError(f"sweep.{d} = {raw!r} has repeated values")
            coords[d] = vals
        self._set("sweep", coords)
        self._set("_members", tuple(members))

    @property
    def members(self) -> tuple[Member, ...]:
        """The members of the sweep grid, in grid order (one member, this scene, if none).

        Each :class:`Member` holds its grid position, the swept values and the member
        scene (all seeds; None when it is above the stability bound and will not run).
        """
        found = getattr(self, "_members", None)
        if found is None:
            return (Member(0, (), {}, self, ""),)
        return found

    @property
    def sweep_dims(self) -> tuple[str, ...]:
        """The swept fields, in table order (empty without a sweep)."""
        return tuple(self.sweep)

    def _check_seeds(self) -> None:
        s = self.seeds
        if isinstance(s, bool):
            raise SceneError(f"seeds = {s!r} is neither a count nor a list of integers")
        if isinstance(s, int | np.integer):
            self._set("seeds", check_int("seeds", s, lo=1, hi=SEEDS_LIMIT))
            return
        if isinstance(s, list | tuple | np.ndarray):
            out = [check_int("seeds[]", v, lo=0, hi=2**63 - 1) for v in list(s)]
            if not out:
                raise SceneError("seeds = [] is empty: give a count >= 1 or a list of seeds")
            if len(set(out)) != len(out):
                raise SceneError(f"seeds = {out!r} has repeated values")
            self._set("seeds", out)
            return
        raise SceneError(f"seeds = {s!r} is neither a count nor a list of integers")

    def _check_initial(self) -> None:
        init = self.initial
        if isinstance(init, str):
            if init != "uniform":
                raise SceneError(
                    f"initial = {init!r} is not 'uniform' or an array of shape (L,) or "
                    "(n_seeds, L)"
                )
            if self.high == 0.0:
                raise SceneError(
                    "low = high = 0: the column is empty (mass B = 0), so the density "
                    "B^2 / (2 H) is undefined; need high > 0"
                )
            if self.high < MASS_MIN:
                raise SceneError(
                    f"high = {self.high!r} is too small: allowed high >= {MASS_MIN:g} (an "
                    "almost empty column; below it B^2 / (2 H) underflows float64)"
                )
            return
        raw = _real_array("initial", init)
        arr = raw.astype(np.float64)
        n = self.n_seeds
        if arr.shape not in ((self.L,), (n, self.L)):
            raise SceneError(
                f"initial has shape {arr.shape}: allowed ({self.L},) or ({n}, {self.L}) "
                f"for L = {self.L} and {n} seeds"
            )
        if not np.all(np.isfinite(arr)):
            raise SceneError("initial holds non-finite densities: allowed [0, 1]")
        if arr.min() < 0 or arr.max() > 1:
            raise SceneError(
                f"initial holds densities from {float(arr.min())!r} to {float(arr.max())!r}: "
                "allowed [0, 1]"
            )
        mass = np.sum(arr.reshape(-1, self.L), axis=1)
        small = np.flatnonzero(mass < MASS_MIN)
        if small.size:
            j = int(small[0])
            which = "" if arr.ndim == 1 else f" (row {j})"
            if mass[j] == 0.0:
                raise SceneError(
                    f"initial{which} is all zeros: the column is empty (mass B = 0), so the "
                    "density B^2 / (2 H) is undefined"
                )
            raise SceneError(
                f"initial{which} holds a mass B = {float(mass[j])!r}: allowed B >= "
                f"{MASS_MIN:g} (below it B^2 / (2 H) underflows float64)"
            )
        self._set("initial", arr)

    def _check_size(self) -> None:
        """Refuse scenes whose arrays cannot fit (before any work, not after a run)."""
        n, L = self.n_seeds, self.L
        if n * L > VALUES_LIMIT:
            raise SceneError(
                f"seeds x L = {n} x {L} = {n * L:.3g} densities is too large: allowed "
                f"<= {VALUES_LIMIT:.3g} ({VALUES_LIMIT * 8 / 2**30:g} GiB of float64)"
            )
        if self.profiles:
            n_out = np.size(self.times) if self.times is not None else self.n_times + 1
            if n * n_out * L > VALUES_LIMIT:
                raise SceneError(
                    f"profiles = true needs seeds x times x L = {n} x {n_out} x {L} = "
                    f"{n * n_out * L:.3g} densities: allowed <= {VALUES_LIMIT:.3g} "
                    f"({VALUES_LIMIT * 8 / 2**30:g} GiB); use fewer output times or seeds"
                )

    def _check_times(self) -> None:
        raw = _real_array("times", self.times)
        if raw.ndim != 1:
            raise SceneError(f"times has shape {raw.shape}: allowed a flat list of times "
                             "(shape (n,))")
        t = raw.astype(np.float64)
        if t.size == 0:
            raise SceneError("times = [] is empty")
        if not np.all(np.isfinite(t)) or t.min() < 0 or t.max() > T_LIMIT:
            raise SceneError(
                f"times = {t.tolist()!r}: every time must be finite and in [0, {T_LIMIT:g}]"
            )
        if np.any(np.diff(t) <= 0):
            raise SceneError(f"times = {t.tolist()!r} is not strictly increasing")
        self._set("times", t)

    # ------------------------------------------------------------------ derived
    @property
    def seed_list(self) -> list[int]:
        """The seeds as a list of ints."""
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)

    @property
    def n_seeds(self) -> int:
        return self.seeds if isinstance(self.seeds, int) else len(self.seeds)

    def output_times(self) -> npt.NDArray[np.float64]:
        """Output times (float64), relative to the origin."""
        if self.times is not None:
            return np.asarray(self.times, dtype=np.float64)
        return log_times(self.t_max, self.n_times, integer=self.map_clock)

    def times_list(self) -> list[float] | None:
        return None if self.times is None else [float(v) for v in np.ravel(self.times)]

    def replace(self, **changes: Any) -> Scene:
        """A new scene with some fields changed (validated again)."""
        d = self.to_dict()
        d.update(changes)
        return Scene(**d)

    # ------------------------------------------------------------------ I/O
    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict of every field (arrays as nested lists, None kept)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif isinstance(v, dict):
                v = {k: (list(x) if isinstance(x, tuple | np.ndarray) else x) for k, x in v.items()}
            elif f.name == "schedule" and v is not None:
                v = [dict(e) for e in v]
            out[f.name] = v
        return out

    def to_toml(self, path: str | os.PathLike[str] | None = None) -> str:
        """TOML text of the scene (fields that are None are left out); write it if ``path``."""
        d = {k: v for k, v in self.to_dict().items() if v is not None}
        sweep = d.pop("sweep", {})
        schedule = d.pop("schedule", None)
        text = tomli_w.dumps(d)
        for entry in schedule or ():  # an array of tables, after the plain keys
            text += "\n[[schedule]]\n" + tomli_w.dumps(entry)
        if sweep:
            text += "\n" + tomli_w.dumps({"sweep": sweep})
        if path is not None:
            write_text(path, text, what="scene file")
        return text

    @classmethod
    def from_toml(cls, source: str | Path) -> Self:
        """Read a scene from a TOML file path or TOML text.

        Raises
        ------
        SceneError
            Naming the file and the problem: a malformed file, unknown keys, wrong types.
        """
        label = "<text>"
        if isinstance(source, Path) or (isinstance(source, str) and _looks_like_path(source)):
            path = Path(source)
            label = str(path)
            if path.is_dir():
                raise SceneError(f"scene file {label}: is a folder, not a TOML file")
            try:
                raw = path.read_bytes()
            except OSError as exc:
                raise SceneError(
                    f"scene file {label}: cannot read it ({exc.strerror or exc})"
                ) from None
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                raise SceneError(
                    f"scene file {label}: not UTF-8 text (byte {exc.start}): TOML files are "
                    "UTF-8; is this a scene file?"
                ) from None
        elif isinstance(source, str):
            text = source
        else:
            raise SceneError(f"scene source {source!r} is neither a path nor TOML text")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SceneError(f"scene file {label}: malformed TOML ({exc})") from None
        if not data:
            raise SceneError(
                f"scene file {label}: holds no fields (empty, or comments only); write the "
                "fields of the run, e.g. L = 128 and t_max = 1e4 (granlog scenes lists "
                "complete examples)"
            )
        return cls.from_dict(data, label=label)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, label: str = "<dict>") -> Self:
        """Make a scene from a plain dict (as read from TOML); errors name ``label``.

        Raises
        ------
        SceneError
            Unknown keys, or an invalid field (the message names the field and the range).
        """
        if not isinstance(data, dict):
            raise SceneError(
                f"scene {label}: expected a table of fields, got {type(data).__name__}"
            )
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(map(str, data)) - known)
        if unknown:
            raise SceneError(
                f"scene {label}: unknown key(s) {', '.join(unknown)}; known keys are "
                f"{', '.join(sorted(known))}"
            )
        try:
            return cls(**data)
        except SceneError as exc:
            raise SceneError(f"scene {label}: {exc}") from None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scene):
            return NotImplemented
        a, b = self.to_dict(), other.to_dict()
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)

    # unhashable (a scene holds arrays and dicts); typeshed's form for an unhashable class
    __hash__: ClassVar[None] = None  # type: ignore[assignment]

    def copy(self) -> Scene:
        return dataclasses.replace(self)

    # ------------------------------------------------------------------ display
    def changed_fields(self) -> dict[str, Any]:
        """The fields that differ from their defaults (arrays summarised by shape)."""
        out: dict[str, Any] = {}
        for name, value in self.to_dict().items():
            default = FIELDS_BY_NAME[name].default
            if _same(value, default):
                continue
            if isinstance(value, list) and value and isinstance(value[0], list) \
                    or name == "initial" and not isinstance(value, str):
                value = f"array{list(np.shape(value))}"
            elif isinstance(value, list) and len(value) > 8:
                value = f"[{value[0]!r}, {value[1]!r}, ..., {value[-1]!r}] ({len(value)})"
            out[name] = value
        return out

    def __repr__(self) -> str:
        fields_ = ", ".join(f"{k}={v!r}" if not (k == "initial" and v.startswith("array"))
                            else f"{k}={v}" for k, v in self.changed_fields().items())
        return f"Scene({fields_})"

    def _repr_html_(self) -> str:
        """A table of the fields that differ from the defaults (Jupyter)."""
        import html

        rows = "".join(
            f"<tr><td><code>{html.escape(k)}</code></td><td>{html.escape(str(v))}</td>"
            f"<td>{html.escape(FIELDS_BY_NAME[k].doc)}</td></tr>"
            for k, v in self.changed_fields().items())
        if not rows:
            rows = "<tr><td colspan='3'>all fields at their defaults</td></tr>"
        return (f"<table><caption>granlog.Scene ({self.n_seeds} seed(s), solver "
                f"{html.escape(self.solver)})</caption><tr><th>field</th><th>value</th>"
                f"<th>meaning</th></tr>{rows}</table>")

    @classmethod
    def bundled(cls, name: str) -> Self:
        """A scene shipped with granlog, by name (``granlog scenes`` lists them).

        Raises
        ------
        SceneError
            When there is no bundled scene of that name (the message lists them).
        """
        return cls.from_toml(scenes.path(name))


def _looks_like_path(source: str) -> bool:
    """A one-line string that names a file (exists, or ends in .toml, or has no '=')."""
    if "\n" in source:
        return False
    if source.endswith(".toml") or "=" not in source:
        return True
    try:
        return Path(source).is_file()
    except OSError:
        return False


def _same(x: Any, y: Any) -> bool:

    if _dicts(x) or _dicts(y):
        return bool(x == y)
    if isinstance(x, list) or isinstance(y, list):
        return np.array_equal(np.asarray(x, dtype=object), np.asarray(y, dtype=object))
    return x == y


def _dicts(x: Any) -> bool:
    """A non-empty list of dicts (a schedule)."""
    return isinstance(x, list) and bool(x) and isinstance(x[0], dict)


#: Largest 1/gamma for which Eq. (30)'s constant c = k D e^{1/gamma} / B (Fermi: times
#: e^{1/gamma} again) stays finite in float64, with margin.
_ASYMPTOTIC_INV_GAMMA = {"exponential": 700.0, "fermi": 350.0}


def _real_array(name: str, value: Any) -> np.ndarray:
    """``value`` as an array of real numbers, or SceneError (no complex, bool, text)."""
    if isinstance(value, str | bytes) or np.ndim(value) == 0 and not isinstance(
            value, np.ndarray):
        raise SceneError(f"{name} = {value!r} is not a list of numbers")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise SceneError(f"{name} is not a numeric array ({exc})") from None
    if arr.dtype.kind == "O":
        try:
            arr = np.array(value.tolist() if isinstance(value, np.ndarray) else value,
                           dtype=np.float64)
        except (TypeError, ValueError) as exc:
            kind = "complex numbers" if "complex" in str(exc) else "values that are not numbers"
            raise SceneError(f"{name} holds {kind}: allowed real numbers") from None
    if arr.dtype.kind == "c":
        raise SceneError(f"{name} holds complex numbers: allowed real numbers")
    if arr.dtype.kind == "b":
        raise SceneError(f"{name} holds booleans: allowed real numbers")
    if arr.dtype.kind not in "iuf":
        shown = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
        raise SceneError(f"{name} = {shown} is not a list of numbers")
    return arr
