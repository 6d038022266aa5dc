"""The house stays enterable: small modules, small functions, shallow nesting, every layout declared once."""

import ast
from pathlib import Path

import numpy as np
import pytest

from salt_core import layouts

CORE = Path(__file__).resolve().parents[1] / "salt_core"
MAX_MODULE_LINES = 800
MAX_FUNCTION_LINES = 150
MAX_DRIVER_LINES = 120
MAX_NESTING = 5
_BLOCKS = (ast.If, ast.For, ast.While, ast.With, ast.Try)


def _functions():
    for path in sorted(CORE.glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield path.name, node


def _depth(node, level=0):
    """Deepest nesting of blocks (if, for, while, with, try) inside ``node``; an elif is no deeper than its if."""
    deepest = level
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            continue
        if isinstance(child, ast.If) and isinstance(node, ast.If) and node.orelse == [child]:
            deepest = max(deepest, _depth(child, level))
        elif isinstance(child, _BLOCKS):
            deepest = max(deepest, _depth(child, level + 1))
        else:
            deepest = max(deepest, _depth(child, level))
    return deepest


@pytest.mark.parametrize("path", sorted(CORE.glob("*.py")), ids=lambda p: p.name)
def test_no_module_is_over_800_lines(path):
    assert len(path.read_text().splitlines()) <= MAX_MODULE_LINES


def test_no_function_is_over_150_lines_and_the_driver_is_short():
    long = [(f, n.name, n.end_lineno - n.lineno + 1) for f, n in _functions()
            if n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES]
    assert long == []
    # the driver: run_trajectory allocates the buffers, _loop is the loop itself
    for name in ("run_trajectory", "_loop"):
        driver = [n for f, n in _functions() if f == "trajectory.py" and n.name == name][0]
        assert driver.end_lineno - driver.lineno + 1 <= MAX_DRIVER_LINES, name


#: the validation layer and the YADE side: every function a screen or two
MAX_VALIDATION_FUNCTION_LINES = 120


def test_no_function_of_the_validation_layer_or_the_yade_side_is_over_120_lines():
    root = CORE.parent
    long = []
    for package in ("comparisons", "yade_scenes"):
        for path in sorted((root / package).glob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = node.end_lineno - node.lineno + 1
                    if n > MAX_VALIDATION_FUNCTION_LINES:
                        long.append((f"{package}/{path.name}", node.name, n))
    assert long == []


def test_nesting_is_at_most_five_blocks():
    deep = [(f, n.name, _depth(n)) for f, n in _functions() if _depth(n) > MAX_NESTING]
    assert deep == []


@pytest.mark.parametrize("layout", layouts.LAYOUTS, ids=lambda lay: lay.name)
def test_every_layout_field_has_a_unit_a_doc_and_its_constant(layout):
    assert len(layout) == len(set(layout.names)) > 0
    for i, name in enumerate(layout.names):
        assert name.isidentifier() and name == name.lower()
        assert isinstance(layout.units[name], str)
        assert layout.docs[name].strip(), f"{layout.name}.{name} has no doc"
        assert getattr(layouts, layout.constant(name)) == i
    assert getattr(layouts, layout.count) == len(layout)
    assert layout.dtype.names == layout.names


def test_each_constant_belongs_to_exactly_one_layout():
    owners = {}
    for layout in layouts.LAYOUTS:
        for const in layout.constants():
            owners.setdefault(const, []).append(layout.name)
    assert {c: o for c, o in owners.items() if len(o) > 1} == {}


def test_an_unknown_field_names_the_fields_there_are():
    with pytest.raises(KeyError, match="jump record has no field 'lenght'; its fields are t_start, t_end"):
        layouts.JUMP.index("lenght")


def test_the_records_of_a_run_have_their_layouts():
    from salt_core.params import SaltationParams
    from salt_core.saltation import simulate
    run = simulate(SaltationParams().replace(flow={"u_star": 0.1}, numerics={"max_jumps": 3}), 2)
    assert run.jumps.shape[1] == layouts.N_JUMP and run.collisions.shape[1] == layouts.N_COLL
    assert run.sectors.shape[1] == layouts.N_SECT and run.spheres.shape[1] == layouts.N_SPH
    assert run.path.shape[1] == layouts.N_PATH
    # the named columns read what their names say
    assert np.allclose(run.jump("length"), run.jump("x_end") - run.jump("x_start"))
    assert np.allclose(run.jump("duration"), run.jump("t_end") - run.jump("t_start"))
    k = layouts.SECT_X
    assert np.array_equal(run.sectors[:, k:k + 9], np.array([run.entry_state(i) for i in range(len(run.sectors))]))


def test_the_event_table_has_a_row_for_every_event():
    from salt_core import events
    codes = {v for k, v in vars(events).items() if k.startswith("EV_") and k != "EV_NONE"}
    codes |= {events.EV_KINK + 1, events.EV_KINK + 2}
    assert set(events.EVENT_TABLE) == codes
    assert all(direction in (-1, 0, 1) for name, modes, direction in events.EVENT_TABLE.values())


def test_codes_have_names():
    assert layouts.MODE_NAMES[layouts.MODE_GROOVE] == "groove"
    assert layouts.STATUS_NAMES[layouts.STUCK] == "stuck"
    assert layouts.ENTRY_NAMES[layouts.ENTRY_LEFT] == "left_zone"
    assert layouts.FAIL_NAMES[layouts.FAIL_EXTENSION_CAP] == "extension_cap"


PACKAGES = ("salt_core", "yade_scenes", "comparisons")


def _imports_of(path: Path, package: str) -> set:
    """The project modules ``path`` imports, at module level or inside a function."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = (package + (f".{node.module}" if node.module else "")) if node.level else (node.module or "")
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)   # `from pkg import module`
    return found


def test_no_import_circle_in_the_package():
    root = CORE.parent
    graph = {}
    for package in PACKAGES:
        for path in sorted((root / package).glob("*.py")):
            name = package if path.stem == "__init__" else f"{package}.{path.stem}"
            graph[name] = _imports_of(path, package)
    graph = {m: sorted(d for d in deps if d in graph and d != m and d not in PACKAGES) for m, deps in graph.items()}
    # depth-first search for a back edge; the circle is reported as the path that closes it
    state, circles = {}, []

    def visit(module, path):
        state[module] = "open"
        for dep in graph[module]:
            if state.get(dep) == "open":
                circles.append(path[path.index(dep):] + [dep])
            elif dep not in state:
                visit(dep, path + [dep])
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert circles == []


def test_the_package_imports_point_one_way():
    # comparisons -> yade_scenes -> salt_core, comparisons -> salt_core: salt_core imports neither of the others
    root = CORE.parent
    for path in sorted(CORE.glob("*.py")):
        assert not {d for d in _imports_of(path, "salt_core") if d.split(".")[0] in ("yade_scenes", "comparisons")}, path
    for path in sorted((root / "yade_scenes").glob("*.py")):
        assert not {d for d in _imports_of(path, "yade_scenes") if d.split(".")[0] == "comparisons"}, path
