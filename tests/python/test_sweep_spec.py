"""The spec expansion of scripts/sweep.py (bridge_sweep.spec): grid sizes,
Latin-hypercube bounds and strata, Sobol bounds, seed reproducibility, and
the refusal of malformed specs. No FMU and no Dask needed."""

import math
import os
import sys

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "scripts"))
from bridge_sweep.spec import Spec, SpecError  # noqa: E402
from bridge_sweep.store import rechunk  # noqa: E402


def rows(spec, size=7):
    """All rows, through the same exact-size chunking the sweep uses."""
    chunks = list(rechunk(spec.frames(size), size))
    assert all(len(c) == size for c in chunks[:-1])
    return pd.concat(chunks, ignore_index=True)


def test_grid_is_the_full_factorial():
    s = Spec("""
[parameters]
loadCase = [1, 2, 3]
J2 = 0.117
k = { low = 2.0, high = 3.0, num = 5 }
c = { distribution = "loguniform", low = 0.01, high = 1.0, num = 3 }
""")
    r = rows(s)
    assert len(s) == len(r) == 3 * 5 * 3
    assert list(r.columns) == ["loadCase", "J2", "k", "c"]
    assert sorted(r["k"].unique()) == pytest.approx([2.0, 2.25, 2.5, 2.75, 3.0])
    assert sorted(r["c"].unique()) == pytest.approx([0.01, 0.1, 1.0])  # evenly spaced in log
    assert (r["J2"] == 0.117).all()
    # every combination exactly once
    assert len(r.drop_duplicates()) == len(r)


@pytest.mark.parametrize("method", ["lhs", "sobol"])
def test_samples_stay_inside_their_ranges(method):
    n = 64
    s = Spec(f"""
[sample]
method = "{method}"
n = {n}
seed = 3
[parameters]
loadCase = [1, 3]
k = {{ low = 2.0, high = 3.0 }}
c = {{ distribution = "loguniform", low = 0.027, high = 0.108 }}
M2 = {{ distribution = "normal", mean = 7.35, std = 1.0, low = 6.0, high = 8.0 }}
""")
    r = rows(s)
    assert len(s) == len(r) == 2 * n
    assert r["k"].between(2.0, 3.0).all() and r["c"].between(0.027, 0.108).all()
    assert r["M2"].between(6.0, 8.0).all()
    # the same sample for each load case (lists are crossed with one sample)
    a, b = r[r.loadCase == 1].reset_index(drop=True), r[r.loadCase == 3].reset_index(drop=True)
    assert np.array_equal(a[["k", "c", "M2"]].to_numpy(), b[["k", "c", "M2"]].to_numpy())


def test_lhs_puts_one_point_in_every_stratum():
    n = 50
    s = Spec(f"""
[sample]
method = "lhs"
n = {n}
seed = 11
[parameters]
k = {{ low = 2.0, high = 3.0 }}
c = {{ distribution = "loguniform", low = 0.01, high = 1.0 }}
""")
    r = rows(s)
    strata_k = np.floor((r["k"] - 2.0) / 1.0 * n).astype(int)
    strata_c = np.floor(np.log(r["c"] / 0.01) / math.log(100.0) * n).astype(int)
    assert sorted(strata_k) == list(range(n))
    assert sorted(strata_c) == list(range(n))


@pytest.mark.parametrize("method", ["lhs", "sobol"])
def test_the_seed_fixes_the_rows(method):
    text = f"""
[sample]
method = "{method}"
n = 32
seed = SEED
[parameters]
k = {{ low = 2.0, high = 3.0 }}
c = {{ low = 0.02, high = 0.1 }}
"""
    a = rows(Spec(text.replace("SEED", "5")))
    b = rows(Spec(text.replace("SEED", "5")), size=5)
    c = rows(Spec(text.replace("SEED", "6")))
    assert a.equals(b)
    assert not np.allclose(a.to_numpy(), c.to_numpy())


@pytest.mark.parametrize("text, words", [
    ("[parameters]\nk = { low = 2.0, high = 3.0 }", "needs num"),
    ("[sample]\nmethod = 'lhs'\n[parameters]\nk = { low = 2.0, high = 3.0 }", "sample.n"),
    ("[sample]\nmethod = 'halton'\n[parameters]\nk = [1]", "sample.method"),
    ("[parameters]\nk = { low = 3.0, high = 2.0, num = 2 }", "high must be > low"),
    ("[parameters]\nk = { distribution = 'beta', low = 0, high = 1, num = 2 }", "unknown distribution"),
    ("[parameters]\nk = []", "empty list"),
    ("[parameters", "spec"),
    # Found by an exploratory test: each was a traceback or ran every row in vain.
    ("sample = 3\n[parameters]\nk = [1]", "sample must be a table"),
    ("parameters = 3", "parameters must be a table"),
    ("[sample]\nmethod = 'lhs'\nn = 4\nseed = 'abc'\n[parameters]\nk = { low = 2.0, high = 3.0 }", "sample.seed"),
    ("[sample]\nmethod = 'lhs'\nn = 1000000000000\n[parameters]\nk = { low = 2.0, high = 3.0 }", "sample.n"),
    ("[sample]\nmetod = 'lhs'\n[parameters]\nk = [1]", "unknown key 'metod'; did you mean method"),
    ("[parameters]\nc = { low = '0.02', high = 0.1, num = 2 }", "low must be a finite number"),
    ("[parameters]\nc = { low = 0.02, high = inf, num = 2 }", "high must be a finite number"),
    ("[parameters]\nM2 = { distribution = 'normal', mean = nan, std = 0.3, num = 2 }", "mean must be a finite"),
    ("[parameters]\nM2 = { distribution = 'normal', mean = 7.0, std = 'x', num = 2 }", "std must be a finite"),
    ("[parameters]\nM2 = { distribution = 'normal', mean = 7.0, std = 0.3, low = 9.0, high = 8.0, num = 2 }",
     "high must be > low"),
    ("[parameters]\nk = { low = 2.0, hihg = 3.0, num = 2 }", "unknown key 'hihg'; did you mean high"),
    ("[parameters]\nJ1 = [0.1, 'abc', true]", "not a mix"),
    ("[parameters]\nk = { low = 2.0, high = 3.0, num = 100000 }\nc = { low = 0.1, high = 0.2, num = 1000 }",
     "more than 10,000,000 points"),
])
def test_malformed_specs_are_refused_with_the_reason(text, words):
    with pytest.raises(SpecError, match=words):
        Spec(text)


def test_dotted_names_are_the_fmus_dotted_variables():
    """`brake.law = [1, 2]` is TOML for a table brake holding law: the
    parameter brake.law, as in a bridge file; a table of range keys stays a
    range."""
    spec = Spec("[parameters]\nbrake.law = [1, 2]\nbrake.c1 = { low = 0.5, high = 2.0, num = 3 }\n"
                "'motor.b1' = -3.0\n")
    assert spec.names == ["brake.law", "brake.c1", "motor.b1"]
    assert len(spec) == 6 and spec.constants == {"motor.b1": -3.0}


def test_ranges_and_booleans_must_fit_the_variables_kind():
    kind = {"loadCase": "Integer", "J1": "Real", "preloaded": "Boolean"}.get
    with pytest.raises(SpecError, match="loadCase is not a real variable"):
        Spec("[parameters]\nloadCase = { low = 1, high = 3, num = 3 }").check_kinds(kind)
    with pytest.raises(SpecError, match="J1 takes numbers"):
        Spec("[parameters]\nJ1 = [true, false]").check_kinds(kind)
    Spec("[parameters]\npreloaded = [true, false]\nJ1 = [0.1, 0.2]\nloadCase = [1, 3]").check_kinds(kind)
