"""The fields of a scene: one table of metadata behind validation and the reference docs.

Every field of :class:`granlog.Scene` has one :class:`FieldSpec` here: its type, default,
allowed range, whether a sweep may vary it and a one-line description. The scene's
validation takes its ranges from this table, and the scene reference of the
documentation is generated from it (``docs/reference/scene.md``), so the two cannot
drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ._checks import check_bool, check_choice, check_int, check_real
from .mobility import MOBILITIES

__all__ = [
    "FieldSpec",
    "SCENE_FIELDS",
    "FIELDS_BY_NAME",
    "SWEEPABLE",
    "SOLVERS",
    "ORIGINS",
    "T_LIMIT",
    "L_LIMIT",
    "GAMMA_RANGE",
    "VALUES_LIMIT",
    "MASS_MIN",
    "SEEDS_LIMIT",
    "N_TIMES_LIMIT",
    "RTOL_MIN",
    "ATOL_MIN",
    "range_text",
    "SCHEDULE_KEYS",
    "SCHEDULE_LIMIT",
    "TARGET_REFERENCES",
    "KIND_TYPES",
]

#: The solvers a scene may name (``auto`` picks one of the others).
SOLVERS = ("map", "ode", "meanfield", "asymptotic", "hybrid", "auto")
#: What ``target_error`` is measured against (``auto``): Eq. (9) or the map Eq. (10).
TARGET_REFERENCES = ("ode", "map")
#: Where the clock starts.
ORIGINS = ("start", "gap")
#: Largest model time a scene may ask for: float64 still resolves a unit step there
#: for the map (2**53 ~ 9e15); we keep a decade of margin.
T_LIMIT = 1e15
#: Largest lattice a scene may ask for (memory: one float64 profile is 8 L bytes per seed).
L_LIMIT = 100_000_000
#: Allowed gamma: inside it 1/gamma, alpha/gamma and the Fermi bound stay finite and
#: warning-free in float64 (outside, 1/gamma or (alpha - 1)/gamma overflow).
GAMMA_RANGE = (1e-100, 1e100)
#: Largest float64 array a scene may ask for (the state n_seeds x L, or the profiles
#: n_seeds x n_out x L): 2**30 values = 8 GiB. Larger asks fail here, not after a run.
VALUES_LIMIT = 2**30
#: Smallest mass B = sum rho of a start (and smallest ``high`` of a uniform start): below
#: it B^2 / (2 H) underflows float64 (B^2 < 1e-308) and densities go subnormal.
MASS_MIN = 1e-100
#: Smallest tolerances of the adaptive solvers: a relative tolerance below ~50 ulp
#: (1e-14) cannot be met in float64 (the step size collapses), and an absolute
#: tolerance below 1e-30 asks for densities no observable resolves.
RTOL_MIN = 1e-14
ATOL_MIN = 1e-30
#: Largest seed count.
SEEDS_LIMIT = 10_000_000
#: Largest number of log-spaced output times.
N_TIMES_LIMIT = 1_000_000
#: Keys of a ``schedule`` entry: the time it takes effect and the values in force from then.
SCHEDULE_KEYS = ("t", "gamma", "D")
#: Largest number of ``schedule`` entries.
SCHEDULE_LIMIT = 100_000

#: The type of a field of each kind, in words (TOML / Python), for the reference docs.
KIND_TYPES: dict[str, str] = {
    "int": "integer",
    "float": "float",
    "bool": "bool",
    "choice": "string (one of)",
    "seeds": "integer or list of integers",
    "initial": "string or array",
    "times": "list of floats",
    "path": "path",
    "str": "string",
    "table": "table of lists",
    "schedule": "list of tables",
}


@dataclass(frozen=True)
class FieldSpec:
    """Metadata of one scene field.

    Parameters
    ----------
    name : str
        Field name (TOML key and keyword of :class:`~granlog.Scene`).
    kind : str
        ``"int"``, ``"float"``, ``"bool"``, ``"choice"`` (checked here), or a kind the
        scene checks itself (``"seeds"``, ``"initial"``, ``"times"``, ``"path"``,
        ``"str"``, ``"table"``, ``"schedule"``).
    default : object
        Default value.
    doc : str
        One line: what the field means.
    lo, hi : float, optional
        Range bounds (``lo_open`` / ``hi_open``: strict).
    choices : tuple of str
        Allowed values of a ``"choice"`` field.
    sweepable : bool
        Whether a sweep may vary the field.
    note : str
        Further constraints, in words (shown in the reference).
    """

    name: str
    kind: str
    default: Any
    doc: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    sweepable: bool = False
    note: str = ""

    def check(self, value: Any) -> Any:
        """The normalised value, or :class:`~granlog.SceneError` naming field and range.

        Only the simple kinds (int, float, bool, choice) are checked here.
        """
        if self.kind == "int":
            return check_int(self.name, value, lo=self.lo, hi=self.hi)
        if self.kind == "float":
            return check_real(self.name, value, lo=self.lo, hi=self.hi, lo_open=self.lo_open,
                              hi_open=self.hi_open)
        if self.kind == "bool":
            return check_bool(self.name, value)
        if self.kind == "choice":
            return check_choice(self.name, value, self.choices)
        raise TypeError(f"field {self.name}: kind {self.kind!r} is checked by the scene")

    @property
    def type_text(self) -> str:
        """The field's type in words (for the reference docs)."""
        return KIND_TYPES[self.kind]

    @property
    def allowed(self) -> str:
        """The allowed values in words (for the reference docs)."""
        if self.kind == "choice":
            return " | ".join(repr(c) for c in self.choices)
        if self.kind == "bool":
            return "true | false"
        text = range_text(self.lo, self.hi, self.lo_open, self.hi_open)
        return text if not self.note else (f"{text}; {self.note}" if text else self.note)


def _num(x: float) -> str:
    if isinstance(x, float) and x != 0 and not 1e-4 <= abs(x) < 1e6:
        return f"{x:g}"
    return repr(x)


def range_text(lo: float | None, hi: float | None, lo_open: bool = False,
               hi_open: bool = False) -> str:
    """An interval in words: ``[0.0, 1.0]``, ``> 0``, ``(0.0, 0.1)`` ..."""
    if lo is None and hi is None:
        return ""
    if hi is None:
        return f"{'>' if lo_open else '>='} {_num(lo)}"  # type: ignore[arg-type]
    if lo is None:
        return f"{'<' if hi_open else '<='} {_num(hi)}"
    return f"{'(' if lo_open else '['}{_num(lo)}, {_num(hi)}{')' if hi_open else ']'}"


#: Every scene field, in the order of :class:`~granlog.Scene`.
SCENE_FIELDS: tuple[FieldSpec, ...] = (
    FieldSpec("L", "int", 1024, "number of lattice sites z = 1..L", lo=2, hi=L_LIMIT,
              sweepable=True, note=f"seeds x L <= 2**{VALUES_LIMIT.bit_length() - 1}"),
    FieldSpec("gamma", "float", 1.0, "tapping parameter gamma of the mobility", lo=0.0,
              lo_open=True, sweepable=True,
              note=f"within [{GAMMA_RANGE[0]:g}, {GAMMA_RANGE[1]:g}]"),
    FieldSpec("D", "float", 1.0, "rate constant D (the map's step is D times the flux "
              "difference)", lo=0.0, lo_open=True, sweepable=True,
              note="map with check = true: D <= min(1/m(0), 1/M(gamma)), the stability bound"),
    FieldSpec("mobility", "choice", "exponential", "mobility law: Eq. (5) or the Fermi-like "
              "law of the Discussion", choices=MOBILITIES, sweepable=True),
    FieldSpec("initial", "initial", "uniform", "initial densities: 'uniform' (per seed s, "
              "numpy.random.default_rng(s).uniform(low, high, L)) or an array",
              note="'uniform', or real numbers in [0, 1] of shape (L,) or (n_seeds, L), mass "
                   f">= {MASS_MIN:g}"),
    FieldSpec("low", "float", 0.0, "lower bound of the uniform initial densities", lo=0.0,
              hi=1.0, sweepable=True, note="low <= high"),
    FieldSpec("high", "float", 1.0, "upper bound of the uniform initial densities", lo=0.0,
              hi=1.0, sweepable=True, note=f"high >= {MASS_MIN:g} for a uniform start"),
    FieldSpec("seeds", "seeds", 1, "a count n (seeds 0..n-1) or a list of distinct seeds",
              note=f"count in [1, {SEEDS_LIMIT:g}], or distinct integers in [0, 2**63 - 1]"),
    FieldSpec("t_max", "float", 1e6, "last output time (model time from the origin)", lo=0.0,
              hi=T_LIMIT, lo_open=True),
    FieldSpec("n_times", "int", 50, "number of log-spaced output times from 1 to t_max "
              "(0 is added)", lo=1, hi=N_TIMES_LIMIT),
    FieldSpec("times", "times", None, "explicit output times (override t_max and n_times)",
              note=f"a list of finite times in [0, {T_LIMIT:g}], strictly increasing; "
                   "integers for the map"),
    FieldSpec("origin", "choice", "start", "time origin: the initial state, or per seed the "
              "step at which the interface gap first rises to gap_threshold",
              choices=ORIGINS),
    FieldSpec("gap_threshold", "float", 0.8, "gap that starts the clock when origin = "
              "'gap'", lo=0.0, hi=1.0, lo_open=True, sweepable=True),
    FieldSpec("interface_threshold", "float", 1e-6, "a site is occupied when rho > this; "
              "the interface is the top-most occupied site", lo=0.0, hi=0.1, lo_open=True,
              hi_open=True, sweepable=True),
    FieldSpec("origin_max", "float", 1e8, "longest search for the gap origin (steps or model "
              "time)", lo=1.0, hi=T_LIMIT),
    FieldSpec("solver", "choice", "map", "which level of the model to solve ('hybrid': the "
              "map until t_switch, then the lattice equation from the map's state)",
              choices=SOLVERS),
    FieldSpec("rtol", "float", 1e-8, "relative tolerance of the adaptive solvers",
              lo=RTOL_MIN, hi=0.1, hi_open=True,
              note="below 1e-14 float64 round-off, not the tolerance, sets the error"),
    FieldSpec("atol", "float", 1e-12, "absolute tolerance of the adaptive solvers",
              lo=ATOL_MIN, hi=0.1, hi_open=True),
    FieldSpec("profiles", "bool", False, "store rho(seed, time, z) at every output time",
              note="not with meanfield or asymptotic"),
    FieldSpec("check", "bool", True, "enforce the stability bound of the map (false: a run "
              "that leaves [0, 1] stops with seed, step and site)"),
    FieldSpec("meanfield_prefactor", "float", 1.0, "prefactor k of the mean-field equation "
              "B da/dt = k D a^2 m(a / (1 - a))", lo=0.0, lo_open=True, sweepable=True),
    FieldSpec("target_error", "float", 1e-6, "error target in density for solver = 'auto' "
              "(measured against target_reference)", lo=0.0, hi=0.1, lo_open=True,
              hi_open=True),
    FieldSpec("start_from", "path", None, "archive whose last state (rho_last at t_last) is "
              "the initial state", note="a path to a run archive"),
    FieldSpec("name", "str", "", "free label"),
    FieldSpec("sweep", "table", {}, "lists of values of sweepable fields: the sweep grid "
              "(outer product)", note="sweepable fields only, non-empty lists of distinct "
                                      "scalars"),
    FieldSpec("schedule", "schedule", None, "changes of gamma and D during the run: entries "
              "{t, gamma and/or D}, the values in force from absolute model time t on (before "
              "the first entry the scene's own gamma and D hold)",
              note=f"entries with t in [0, {T_LIMIT:g}] strictly increasing (integers for the "
                   "map), gamma and D as the scene fields, each segment within the stability "
                   "bound of the map (check = true); not with solver = 'asymptotic'"),
    FieldSpec("t_switch", "float", 10000.0, "solver = 'hybrid': the time (on the output "
              "axis, from the origin) at which the map hands its state to the lattice "
              "equation", lo=0.0, hi=T_LIMIT,
              note="an integer (the map counts whole steps)"),
    FieldSpec("target_reference", "choice", "ode", "what target_error of solver = 'auto' is "
              "measured against: the lattice equation Eq. (9) ('ode'), or the paper's map "
              "Eq. (10) ('map': auto runs the hybrid or the map)",
              choices=TARGET_REFERENCES),
)

#: name -> spec
FIELDS_BY_NAME: dict[str, FieldSpec] = {f.name: f for f in SCENE_FIELDS}
#: Fields a sweep may vary: the model and the initial state. Fields that would change
#: the time axis or the set of variables (times, t_max, n_times, solver, origin,
#: profiles) or the seeds (already a dimension) cannot be swept.
#: (Listed in this order in messages; the same set as the specs marked sweepable.)
SWEEPABLE: tuple[str, ...] = ("gamma", "D", "L", "mobility", "low", "high", "gap_threshold",
                              "interface_threshold", "meanfield_prefactor")
assert set(SWEEPABLE) == {f.name for f in SCENE_FIELDS if f.sweepable}
assert {f.kind for f in SCENE_FIELDS} <= set(KIND_TYPES)
