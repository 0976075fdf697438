"""The table of control laws (issue 10, part 2): one row per law, everything derived from it.

Three guarantees, each by what the code does rather than by what it says:

1. No module outside ``models/control.py`` lists strategies (an AST scan of the product code).
2. Every row of ``LAWS`` dispatches to its own function, and a code past the table raises: a row
   added without its branch in ``damping_law`` fails here.
3. ``reads_acceleration`` says what each law actually reads (perturb z2'' and z1'').
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

from models import control
from models.control import LAWS, STRATEGIES, damping_law
from models.errors import InputError
from models.vehicle import QuarterCar, switching_thresholds

REPO = Path(__file__).resolve().parents[1]
PRODUCT_DIRS = ("models", "pipeline", "flows", "reports", "scripts", "bench")

# The strategy names as the tests know them (tests may list them; the product may not).
NAMES = ("passive", "sh", "gh", "add", "sh-add", "gh-add", "mixed-sh-gh", "improved-sh-gh-add",
         "clipped-hybrid")
# "passive" alone is allowed outside control.py: it is the reference every reduction is measured
# against (control.REFERENCE), and reading "passive" in a comparison does not list strategies.
SINGLE_OK = {"passive", "Passive"}

CAR = QuarterCar.from_paper()
B1, B2 = switching_thresholds(CAR)
ARGS = ("z2d", "z1d", "z2dd", "z1dd", "c_passive", "c_min", "c_max", "b1", "b2", "u", "gain")


def test_strategies_are_the_table_names_in_the_fixed_order():
    assert STRATEGIES == NAMES == tuple(law.name for law in LAWS)
    assert [control.strategy_code(n) for n in NAMES] == list(range(len(NAMES)))
    assert set(control.PAPER_STRATEGIES) <= set(STRATEGIES)
    assert control.PROPOSED in STRATEGIES and control.REFERENCE == STRATEGIES[0]


def test_table_rows_are_complete_and_distinct():
    for law in LAWS:
        assert law.label and law.summary and "\n" not in law.summary
        assert re.fullmatch(r"#[0-9A-F]{6}", law.colour), law
        assert all(32 <= int(e) <= 45 for e in law.equations), law  # the paper's eqs 32-45
        with pytest.raises(AttributeError):
            law.name = "x"  # frozen
    for field in ("name", "label", "colour", "fn"):
        values = [getattr(law, field) for law in LAWS]
        assert len(set(values)) == len(values), field
    # the paper's own numbers for the laws it defines
    assert control.law("sh-add").equations == ("36", "32", "34")
    assert control.law("improved-sh-gh-add").equations[0] == "45"
    assert control.law("improved-sh-gh-add").label == "Improved SH-GH-ADD"


def test_unknown_strategy_is_an_input_error_naming_the_allowed():
    with pytest.raises(InputError, match="strategy must be one of passive, sh, .*'skyhook'"):
        control.strategy_code("skyhook")
    with pytest.raises(ValueError):  # InputError is a ValueError: old callers keep working
        control.law("sh_add")
    with pytest.raises(InputError, match="rows of models.control.LAWS"):
        control.reads_acceleration([0, len(LAWS)])
    with pytest.raises(InputError):
        control.reads_acceleration([-1])


def test_strategy_help_has_one_line_per_law_with_its_equations():
    lines = control.strategy_help().splitlines()
    assert [ln.split(":")[0] for ln in lines] == list(STRATEGIES)
    assert "(eqs 36, 32, 34)" in lines[STRATEGIES.index("sh-add")]


def test_report_labels_and_colours_come_from_the_table():
    from reports import figures, route_data

    assert route_data.LABELS == {law.name: law.label for law in LAWS}
    assert [route_data.label(s) for s in STRATEGIES] == [law.label for law in LAWS]
    assert [figures.style(s, STRATEGIES)["color"] for s in STRATEGIES] == [
        law.colour for law in LAWS]
    assert route_data.order_strategies(reversed(STRATEGIES)) == list(STRATEGIES)


# --- 1. nobody else lists strategies --------------------------------------------------------

def _docstring_nodes(tree) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                ids.add(id(body[0].value))
    return ids


def strategy_listings(source: str, names=NAMES, labels=None) -> list[tuple[int, str]]:
    """(line, why) of every place ``source`` names strategies itself.

    Flags: a string equal to a strategy name or label (``passive`` alone excepted); a string
    holding a quoted name (code in a string); a tuple, list, set or dict display with two or
    more names (``passive`` included).
    """
    labels = labels if labels is not None else [law.label for law in LAWS]
    known = set(names) | set(labels)
    quoted = re.compile("[\"'](" + "|".join(re.escape(n) for n in names if n not in SINGLE_OK)
                        + ")[\"']")
    tree = ast.parse(source)
    docs = _docstring_nodes(tree)
    hits = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            if node.value in known and node.value not in SINGLE_OK:
                hits.append((node.lineno, f"literal {node.value!r}"))
            elif quoted.search(node.value):
                hits.append((node.lineno, f"quoted name in a string: {quoted.search(node.value)[0]}"))
        elts = (node.elts if isinstance(node, (ast.Tuple, ast.List, ast.Set)) else
                node.keys if isinstance(node, ast.Dict) else [])
        listed = [e.value for e in elts if isinstance(e, ast.Constant) and e.value in known]
        if len(listed) >= 2:
            hits.append((node.lineno, f"hand-written list of strategies {listed!r}"))
    return hits


def test_scanner_finds_the_listings_it_is_meant_to_find():
    bad = ('A = ("passive", "sh", "gh")\n'
           'B = {"passive": 1, "mixed-sh-gh": 2}\n'
           'run("improved-sh-gh-add")\n'
           'CODE = """simulate(p, \'sh-add\')"""\n'
           'LABEL = "Improved SH-GH-ADD"\n')
    lines = sorted({ln for ln, _ in strategy_listings(bad)})
    assert lines == [1, 2, 3, 4, 5]
    ok = ('"""Docstring about the sh-add law and "gh-add"."""\n'
          'ref = df[df.strategy == "passive"]\n'
          'x = f"{s} vs passive"\n'
          'names = tuple(law.name for law in LAWS)\n')
    assert strategy_listings(ok) == []


def test_no_module_outside_control_lists_strategies():
    found = []
    for folder in PRODUCT_DIRS:
        for path in sorted((REPO / folder).rglob("*.py")):
            rel = path.relative_to(REPO).as_posix()
            if rel == "models/control.py":
                continue
            for line, why in strategy_listings(path.read_text(encoding="utf-8")):
                found.append(f"{rel}:{line}: {why}")
    assert not found, ("strategies are listed once, in models/control.py LAWS; derive from "
                       "STRATEGIES / LAWS / PAPER_STRATEGIES instead:\n" + "\n".join(found))


# --- 2. every row reaches its own function; nothing falls through ---------------------------

def _samples(rng, n):
    """Random sensor values over several decades, both signs, with exact zeros mixed in."""
    def draw():
        x = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-3, 1.5, n)
        x[rng.random(n) < 0.05] = 0.0
        return x
    z2d, z1d, z2dd, z1dd = (draw() for _ in range(4))
    return z2d * 0.1, z1d * 0.1, z2dd, z1dd


def _params(rng):
    c_min = rng.uniform(500, 5000)
    return dict(c_passive=rng.uniform(5000, 15000), c_min=c_min, c_max=c_min + rng.uniform(1e4, 4e4),
                b1=rng.uniform(5, 20), b2=rng.uniform(3, 10), u=rng.uniform(0.1, 0.9),
                gain=rng.uniform(1e4, 5e4))


def _run(fn, *args, code=None):
    if code is None:
        return np.array([fn(*a) for a in zip(*args)])
    return np.array([fn(code, *a) for a in zip(*args)])


@pytest.mark.parametrize("code", range(len(LAWS)), ids=STRATEGIES)
def test_each_row_dispatches_to_its_own_function(code):
    rng = np.random.default_rng(100 + code)
    z2d, z1d, z2dd, z1dd = _samples(rng, 400)
    p = _params(rng)
    cols = [z2d, z1d, z2dd, z1dd] + [np.full(z2d.size, p[k]) for k in ARGS[4:]]
    got = _run(damping_law, *cols, code=code)
    own = _run(LAWS[code].fn, *cols)
    np.testing.assert_array_equal(got, own)
    assert np.all(np.isfinite(got)) and np.all(got >= 0)
    # and not the function of any other row (each law differs somewhere on these samples)
    for other, law in enumerate(LAWS):
        if other != code:
            assert np.any(_run(law.fn, *cols) != own), (STRATEGIES[code], law.name)


@pytest.mark.parametrize("code", [len(LAWS), len(LAWS) + 1, 99, -1])
def test_code_past_the_table_raises_instead_of_falling_through(code):
    with pytest.raises(ValueError, match="unknown strategy code"):
        damping_law(code, 0.1, -0.2, 1.0, -1.0, 1e4, 3330.0, 3e4, B1, B2, 0.3, 3e4)


def test_damping_wrapper_uses_the_row_of_the_name():
    args = (0.2, 0.1, 0.0, -0.5)
    for law in LAWS:
        want = law.fn(*args, CAR.c_passive, CAR.c_min, CAR.c_max, B1, B2,
                      control.MIXED_WEIGHT, CAR.c_max)
        assert control.damping(law.name, *args, CAR) == want


# --- 3. reads_acceleration is what the law reads -------------------------------------------

@pytest.mark.parametrize("code", range(len(LAWS)), ids=STRATEGIES)
def test_reads_acceleration_matches_what_the_law_reads(code):
    law = LAWS[code]
    rng = np.random.default_rng(7 + code)
    n = 600
    z2d, z1d, z2dd, z1dd = _samples(rng, n)
    p = _params(rng)
    const = [np.full(n, p[k]) for k in ARGS[4:]]
    base = _run(law.fn, z2d, z1d, z2dd, z1dd, *const)
    _, _, z2dd_b, z1dd_b = _samples(rng, n)
    body = _run(law.fn, z2d, z1d, z2dd_b, z1dd, *const)
    wheel = _run(law.fn, z2d, z1d, z2dd, z1dd_b, *const)
    reads = bool(np.any(body != base) or np.any(wheel != base))
    assert reads == law.reads_acceleration, law.name
    assert control.reads_acceleration([code])[0] == law.reads_acceleration
    # velocities are read by every law but passive
    velo = _run(law.fn, *_samples(rng, n)[:2], z2dd, z1dd, *const)
    assert bool(np.any(velo != base)) == (law.name != "passive")


def test_multibody_derives_its_acceleration_needs_from_the_table():
    from models import multibody

    assert not hasattr(multibody, "ACCEL_CODES")
    src = (REPO / "models" / "multibody.py").read_text()
    assert not re.search(r"codes\[\w+\]\s*==\s*\d", src), "hand-kept code list in multibody.py"
    np.testing.assert_array_equal(control.reads_acceleration(np.arange(len(LAWS))),
                                  [law.reads_acceleration for law in LAWS])


# --- the paper's open case: eq 45 at z1'' = 0 ------------------------------------------------

def test_improved_law_uses_sh_add_when_the_wheel_acceleration_is_exactly_zero():
    # z2' = 0.2, z1' = 0.1: v_d = 0.1; z2'' = 0 < b2 |z2'|: SH-ADD takes SH, z2' v_d > 0: c_max.
    # GH-ADD at z1'' = 0 and z1' != 0 takes wheel ADD: z1'' v_d = 0, not < 0: c_min.
    state = (0.2, 0.1, 0.0, 0.0)
    sh_add = control.damping("sh-add", *state, CAR)
    gh_add = control.damping("gh-add", *state, CAR)
    assert (sh_add, gh_add) == (CAR.c_max, CAR.c_min)
    assert control.damping("improved-sh-gh-add", *state, CAR) == CAR.c_max
    down = (*state[:3], -1e-12)  # the wheel just accelerating down: GH-ADD (wheel ADD: c_max)
    assert control.damping("improved-sh-gh-add", *down, CAR) == control.damping(
        "gh-add", *down, CAR) == CAR.c_max
