"""A TOML spec of lists and ranges, expanded into sweep rows.

    [sample]
    method = "lhs"      # "grid", "lhs" (Latin hypercube) or "sobol"
    n = 1000            # lhs / sobol: points in the space of the ranges
    seed = 1            # lhs / sobol: the same seed gives the same rows

    [parameters]
    loadCase = [1, 3]                                   # a list: every value (crossed)
    J2 = 0.117                                          # a scalar: every row
    c = { distribution = "loguniform", low = 0.027, high = 0.108 }
    k = { distribution = "uniform", low = 2.0, high = 3.0, num = 5 }   # num: grid points
    M2 = { distribution = "normal", mean = 7.35, std = 0.3, low = 6.5 }  # low/high truncate

Lists are always crossed (a full factorial). Ranges are crossed too with
method = "grid" (`num` points each, evenly spaced, in log space for
loguniform); with "lhs" or "sobol" they are sampled jointly, n points from
scipy.stats.qmc mapped through each distribution's inverse CDF, and that one
sample is crossed with the lists (so every load case sees the same points).
Rows come out list-major: all points of the first list combination first.
"""

import itertools
import math
import tomllib

import numpy as np
from scipy import stats
from scipy.stats import qmc

METHODS = ("grid", "lhs", "sobol")
SAMPLE_KEYS = ("method", "n", "seed")
RANGE_KEYS = ("distribution", "low", "high", "mean", "std", "num")
# The most points of the ranges a spec may ask for: they are held in memory
# as one array while the rows are made.
MAX_POINTS = 10_000_000


class SpecError(SystemExit):
    pass


def _is_number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _unknown(source, where, keys, allowed):
    """SpecError naming the first key of `keys` not in `allowed`, with the closest allowed one."""
    import difflib
    for k in keys:
        if k not in allowed:
            close = difflib.get_close_matches(k, allowed, n=1)
            hint = f"; did you mean {close[0]}?" if close else f" (known: {', '.join(allowed)})"
            raise SpecError(f"{source}: {where}: unknown key '{k}'{hint}")


def _parameters(source, table, prefix=""):
    """{name: value} with dotted names: `brake.law = [1, 2]` (a table brake
    holding law) is the parameter brake.law; a table with range keys
    (low, high, ...) is a range."""
    flat = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value and not any(k in RANGE_KEYS for k in value):
            flat.update(_parameters(source, value, name + "."))
        else:
            flat[name] = value
    return flat


def _distribution(name, r, source="spec"):
    _unknown(source, name, list(r), RANGE_KEYS)
    for k in ("low", "high", "mean", "std"):
        if k in r and not (_is_number(r[k]) and math.isfinite(r[k])):
            raise SpecError(f"{source}: {name}: {k} must be a finite number (got {r[k]!r})")
    if "num" in r and not (isinstance(r["num"], int) and not isinstance(r["num"], bool) and 1 <= r["num"] <= MAX_POINTS):
        raise SpecError(f"{source}: {name}: num must be an integer in [1, {MAX_POINTS:,}] (got {r['num']!r})")
    d = r.get("distribution", "uniform")
    need = {"uniform": ("low", "high"), "loguniform": ("low", "high"), "normal": ("mean", "std")}
    if d not in need:
        raise SpecError(f"{source}: {name}: unknown distribution '{d}' (uniform, loguniform, normal)")
    missing = [k for k in need[d] if k not in r]
    if missing:
        raise SpecError(f"{source}: {name}: a {d} range needs {', '.join(missing)}")
    if d == "uniform":
        if not r["high"] > r["low"]:
            raise SpecError(f"{source}: {name}: high must be > low")
        return d, stats.uniform(loc=r["low"], scale=r["high"] - r["low"])
    if d == "loguniform":
        if not r["high"] > r["low"] > 0:
            raise SpecError(f"{source}: {name}: loguniform needs 0 < low < high")
        return d, stats.loguniform(r["low"], r["high"])
    mean, std = float(r["mean"]), float(r["std"])
    if not std > 0:
        raise SpecError(f"{source}: {name}: std must be > 0")
    if "low" in r and "high" in r and not r["high"] > r["low"]:
        raise SpecError(f"{source}: {name}: high must be > low")
    lo, hi = (r.get("low", -math.inf) - mean) / std, (r.get("high", math.inf) - mean) / std
    return d, stats.truncnorm(lo, hi, loc=mean, scale=std)


class Spec:
    def __init__(self, text, source="spec"):
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise SpecError(f"{source}: {e}")
        self.source = source
        _unknown(source, "the spec", list(doc), ("sample", "parameters"))
        sample = doc.get("sample", {})
        if not isinstance(sample, dict):
            raise SpecError(f"{source}: sample must be a table ([sample] with {', '.join(SAMPLE_KEYS)})")
        _unknown(source, "[sample]", list(sample), SAMPLE_KEYS)
        self.method = sample.get("method", "grid")
        if self.method not in METHODS:
            raise SpecError(f"{source}: sample.method must be one of {', '.join(METHODS)} (got {self.method!r})")
        self.seed = sample.get("seed")
        if self.seed is not None and not (isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0):
            raise SpecError(f"{source}: sample.seed must be an integer >= 0 (got {self.seed!r})")
        self.n = sample.get("n")
        if self.n is not None and not (isinstance(self.n, int) and not isinstance(self.n, bool) and 1 <= self.n <= MAX_POINTS):
            raise SpecError(f"{source}: sample.n must be an integer in [1, {MAX_POINTS:,}] (got {self.n!r})")
        params = doc.get("parameters", {})
        if not isinstance(params, dict):
            raise SpecError(f"{source}: parameters must be a table ([parameters] with one line per variable)")
        params = _parameters(source, params)
        if not params:
            raise SpecError(f"{source}: no [parameters]")
        self.names = list(params)
        self.constants, self.lists, self.ranges = {}, {}, {}
        for name, r in params.items():
            if isinstance(r, list):
                if not r:
                    raise SpecError(f"{source}: {name}: an empty list")
                kinds = {"a Boolean" if isinstance(x, bool) else "a number" if _is_number(x) else
                         "a name" if isinstance(x, str) else "other" for x in r}
                if "other" in kinds or len(kinds) > 1:
                    raise SpecError(f"{source}: {name}: a list of numbers, of true/false or of item names, "
                                    f"not a mix (got {r!r})")
                self.lists[name] = r
            elif isinstance(r, dict):
                self.ranges[name] = (r, *_distribution(name, r, source))
                if self.method == "grid" and not (isinstance(r.get("num"), int) and r["num"] >= 1):
                    raise SpecError(f"{source}: {name}: a range in a grid needs num (points, >= 1)")
            elif isinstance(r, (bool, int, float, str)):
                self.constants[name] = r
            else:
                raise SpecError(f"{source}: {name}: a number, true/false, an item name, a list or a range "
                                f"(got {r!r})")
        if self.method == "grid" and self.ranges and math.prod(r["num"] for r, _, _ in self.ranges.values()) > MAX_POINTS:
            raise SpecError(f"{source}: the grid's ranges give more than {MAX_POINTS:,} points")
        if self.ranges and self.method != "grid":
            if not (isinstance(self.n, int) and self.n >= 1):
                raise SpecError(f"{source}: sample.n (>= 1) is needed for method = '{self.method}'")

    def check_kinds(self, kind_of):
        """Against the FMU's variables (`kind_of(name)`: "Real", "Integer"
        or "Boolean"): a range only for a Real, true/false only for a
        Boolean, before any row is made."""
        for name in self.ranges:
            if kind_of(name) != "Real":
                raise SpecError(f"{self.source}: {name} is not a real variable: give its values as a list, not a range")
        for name, values in [*self.lists.items(), *((n, [v]) for n, v in self.constants.items())]:
            kind = kind_of(name)
            if kind is None:  # the id column: any label
                continue
            if kind != "Boolean" and any(isinstance(x, bool) for x in values):
                raise SpecError(f"{self.source}: {name} takes numbers or item names, not true/false (got {values!r})")
            if kind == "Real" and any(isinstance(x, str) for x in values):
                raise SpecError(f"{self.source}: {name} takes numbers (got {values!r})")

    @classmethod
    def load(cls, path):
        with open(path, "rb") as f:
            return cls(f.read().decode("utf-8"), path)

    def range_points(self):
        """Points of the ranges as an array (points x ranges), in self.ranges order."""
        if not self.ranges:
            return np.empty((1, 0))
        if self.method == "grid":
            axes = []
            for r, d, dist in self.ranges.values():
                lo, hi = dist.support() if d == "normal" else (r["low"], r["high"])
                if d == "normal":  # num points evenly spaced in probability
                    axes.append(dist.ppf((np.arange(r["num"]) + 0.5) / r["num"]))
                elif d == "loguniform":
                    axes.append(np.geomspace(lo, hi, r["num"]))
                else:
                    axes.append(np.linspace(lo, hi, r["num"]))
            return np.array(list(itertools.product(*axes))).reshape(-1, len(axes))
        d = len(self.ranges)
        if self.method == "lhs":
            u = qmc.LatinHypercube(d=d, seed=self.seed).random(self.n)
        else:
            import warnings
            with warnings.catch_warnings():
                # scipy's warning, said once in the sweep's own words below
                warnings.simplefilter("ignore", UserWarning)
                u = qmc.Sobol(d=d, scramble=True, seed=self.seed).random(self.n)
            if self.n & (self.n - 1):
                import sys
                print(f"sweep: note: a Sobol sample is balanced at a power of 2 points; n = {self.n:,} is not "
                      f"(n = {1 << self.n.bit_length():,} would be)", file=sys.stderr)
        return np.column_stack([dist.ppf(u[:, j]) for j, (_, _, dist) in enumerate(self.ranges.values())])

    def n_points(self):
        """How many points the ranges give (1 without ranges)."""
        if not self.ranges:
            return 1
        if self.method == "grid":
            return math.prod(r["num"] for r, _, _ in self.ranges.values())
        return self.n

    def __len__(self):
        return math.prod(len(v) for v in self.lists.values()) * self.n_points()

    def frames(self, size):
        """The rows as DataFrames of at most `size` rows, columns in spec order
        (store.rechunk makes them exactly `size`)."""
        import pandas as pd
        points = self.range_points()
        list_names, range_names = list(self.lists), list(self.ranges)
        for combo in itertools.product(*self.lists.values()):
            for start in range(0, len(points), size):
                block = points[start:start + size]
                cols = {}
                for name in self.names:
                    if name in self.constants:
                        cols[name] = [self.constants[name]] * len(block)
                    elif name in self.lists:
                        cols[name] = [combo[list_names.index(name)]] * len(block)
                    else:
                        cols[name] = block[:, range_names.index(name)]
                yield pd.DataFrame(cols)
