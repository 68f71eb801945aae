"""The package's shape, read from its source with ``ast``: no import cycles, the controller side never reaches
MuJoCo, and no module or function grows past the sizes the layout allows.

Imports inside functions count like top-level ones (a function-local import cannot hide a cycle).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "vgt7sim"
#: Subpackages that hold the controller's side: they must never reach MuJoCo (architecture rule 1).
MUJOCO_FREE = ("vgt7sim.model", "vgt7sim.planning", "vgt7sim.control", "vgt7sim.calibration.model",
               "vgt7sim.calibration.identify", "vgt7sim.calibration.poses", "vgt7sim.calibration.files")
MAX_MODULE_LINES = 450
MAX_FUNCTION_LINES = 80


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@cache
def modules() -> dict[str, Path]:
    """Every module of the package: dotted name -> file."""
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _target(name: str) -> str:
    """The module an imported dotted name lands in (``vgt7sim.sim.mjcf`` for ``from vgt7sim.sim import mjcf``)."""
    mods = modules()
    while name and name not in mods and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


@cache
def imports(module: str) -> frozenset[str]:
    """Every name ``module`` imports anywhere in its source: internal modules, or external top-level packages."""
    tree = ast.parse(modules()[module].read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative import: resolve against this module's package
                base = module.rsplit(".", node.level)[0] if module in modules() else module
                prefix = base + ("." + node.module if node.module else "")
            else:
                prefix = node.module or ""
            names = [f"{prefix}.{a.name}" for a in node.names] + [prefix]
        else:
            continue
        for n in names:
            if n.split(".")[0] == "vgt7sim":
                found.add(_target(n))
            elif n and n != "__future__":
                found.add(n.split(".")[0])
    found.discard(module)
    return frozenset(found)


def internal_graph() -> dict[str, set[str]]:
    mods = modules()
    return {m: {t for t in imports(m) if t in mods} for m in mods}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the directed graph as a list of nodes (first == last), or None (iterative DFS)."""
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    for root in graph:
        if root in state:
            continue
        stack = [(root, iter(sorted(graph[root])))]
        path = [root]
        state[root] = 1
        while stack:
            node, children = stack[-1]
            for child in children:
                if state.get(child) == 1:
                    return path[path.index(child):] + [child]
                if child not in state:
                    state[child] = 1
                    path.append(child)
                    stack.append((child, iter(sorted(graph[child]))))
                    break
            else:
                state[node] = 2
                stack.pop()
                path.pop()
    return None


def reach(module: str) -> set[str]:
    """Everything ``module`` imports, directly or through other modules of the package."""
    graph = internal_graph()
    seen, todo, out = set(), [module], set()
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        for t in imports(m):
            out.add(t)
            if t in graph:
                todo.append(t)
    return out


def test_the_cycle_finder_finds_a_planted_cycle() -> None:
    """The checker itself: a graph with a cycle is caught, one without is not."""
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_import_scanner_sees_function_local_imports(tmp_path) -> None:
    mods = modules()
    assert "vgt7sim.sim.plant" in imports("vgt7sim")  # imported inside vgt7sim.__getattr__ only
    assert "vgt7sim.sim.plant" in imports("vgt7sim.cli.info")  # inside the subcommand's function
    assert "vgt7sim.sim.mjcf" in imports("vgt7sim.sim.plant")  # ``from vgt7sim.sim import mjcf``
    assert len(mods) > 30


def test_no_import_cycles() -> None:
    cycle = find_cycle(internal_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


@pytest.mark.parametrize("package", MUJOCO_FREE)
def test_controller_side_never_reaches_mujoco(package: str) -> None:
    members = [m for m in modules() if m == package or m.startswith(package + ".")]
    assert members
    for m in members:
        reached = reach(m)
        assert "mujoco" not in reached, f"{m} reaches mujoco"
        assert not any(r.startswith("vgt7sim.sim") for r in reached), f"{m} reaches the simulator: {sorted(reached)}"


def test_controller_side_imports_without_mujoco_in_a_fresh_process() -> None:
    """At run time as well: importing the controller side (and the package root) loads no MuJoCo."""
    code = ("import sys, vgt7sim, vgt7sim.model.kinematics, vgt7sim.model.dynamics, vgt7sim.planning.ik, "
            "vgt7sim.planning.planner, vgt7sim.control.ga, vgt7sim.control.cfc, vgt7sim.control.scm, "
            "vgt7sim.tasks.cases, vgt7sim.studies.factors; print('mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_module_and_function_sizes() -> None:
    long_modules, long_functions = [], []
    for name, path in modules().items():
        text = path.read_text()
        n = text.count("\n")
        if n > MAX_MODULE_LINES:
            long_modules.append(f"{name} ({n} lines)")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long_functions.append(f"{name}.{node.name} ({length} lines)")
    assert not long_modules, f"modules over {MAX_MODULE_LINES} lines: {long_modules}"
    assert not long_functions, f"functions over {MAX_FUNCTION_LINES} lines: {long_functions}"


def test_only_the_run_directory_module_names_its_files() -> None:
    """One home for the run format: no other module spells the names of a run directory's files."""
    names = ("timeseries.npz", "params.json", "timing.json", "timeseries.csv", "timing.npz")
    offenders = [f"{m}: {n}" for m, p in modules().items() if m != "vgt7sim.output.run_dir"
                 for n in names if n in p.read_text()]
    assert not offenders, offenders


#: The modules of ``tasks/`` that every part may use: the interface, the registry that finds a task, and the case
#: studies' settings (the gains, bounds and thresholds a task names by its case). Every other module of ``tasks/`` is
#: a task implementation.
TASK_INTERFACE = ("vgt7sim.tasks", "vgt7sim.tasks.base", "vgt7sim.tasks.registry", "vgt7sim.tasks.cases")


def _task_implementations() -> set[str]:
    return {m for m in modules() if m.startswith("vgt7sim.tasks.") and m not in TASK_INTERFACE}


def test_the_controller_side_never_reaches_a_task() -> None:
    for m in [m for m in modules() if m.startswith("vgt7sim.control")]:
        reached = {r for r in reach(m) if r.startswith("vgt7sim.tasks")}
        assert not reached, f"{m} reaches {sorted(reached)}"


def test_nothing_outside_tasks_imports_a_task_implementation() -> None:
    impl = _task_implementations()
    assert {"vgt7sim.tasks.drilling.task", "vgt7sim.tasks.case_task", "vgt7sim.tasks.path_task"} <= impl
    offenders = [f"{m} imports {sorted(imports(m) & impl)}" for m in modules()
                 if not m.startswith("vgt7sim.tasks") and imports(m) & impl]
    assert not offenders, offenders


def test_no_module_outside_tasks_names_a_task() -> None:
    """A new task is one file in ``tasks/``: nothing else spells a task's name (the CLI's help text may, as an
    example of a name to give)."""
    offenders = [m for m, p in modules().items() if not m.startswith("vgt7sim.tasks") and not m.startswith("vgt7sim.cli")
                 and "drill" in p.read_text().lower()]
    assert not offenders, offenders


def test_the_hardware_parts_live_in_hardware_and_the_loop_measures_through_them() -> None:
    import vgt7sim

    for name in ("Sensor", "ActuatorStage", "Hardware", "IdealSensor", "IdealActuator", "ComputationDelay", "ForceLimit",
                 "ForceLag", "ActuatorChain", "Encoders"):
        assert getattr(vgt7sim, name).__module__.startswith("vgt7sim.hardware."), name
    for module in [m for m in modules() if m.startswith("vgt7sim.hardware")]:
        # a part of the hardware is plain code, like a controller (MuJoCo realises the drives from their attributes)
        assert "mujoco" not in reach(module), module
        assert not any(r.startswith("vgt7sim.sim") for r in reach(module)), module
    # the loop reads the plant's joints for the controller only through the sensor
    tree = ast.parse(modules()["vgt7sim.sim.loop"].read_text())
    observation = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == "observation")
    read = {n.attr for n in ast.walk(observation) if isinstance(n, ast.Attribute)}
    assert "measure" in read and not read & {"q", "qd"}, read


#: The package order (architecture rule 11), lowest first: a module imports only from its own package or from a
#: lower row. The root's own modules of the first and last rows may import each other.
PACKAGE_ORDER = (
    ("vgt7sim._version", "vgt7sim.errors", "vgt7sim.params", "vgt7sim.files", "vgt7sim.plugins", "vgt7sim.gl",
     "vgt7sim.linalg", "vgt7sim.libm", "vgt7sim.options"),
    ("vgt7sim.model", "vgt7sim.lti"),
    ("vgt7sim.hardware",),
    ("vgt7sim.planning", "vgt7sim.control"),
    ("vgt7sim.tasks",),
    ("vgt7sim.sim",),
    ("vgt7sim.analysis", "vgt7sim.calibration", "vgt7sim.validation"),
    ("vgt7sim.output",),
    ("vgt7sim.studies",),
    ("vgt7sim.gym",),
    ("vgt7sim.kernels", "vgt7sim.cli", "vgt7sim.__main__", "vgt7sim"),
)
MUTUAL_ROWS = (0, len(PACKAGE_ORDER) - 1)


def _package(module: str) -> str:
    """The row entry of a module: its subpackage (``vgt7sim.sim``), or itself for the root's modules."""
    for row in PACKAGE_ORDER:
        for entry in row:
            if module == entry or (entry.count(".") == 1 and module.startswith(entry + ".")):
                return entry
    raise AssertionError(f"{module} is in no row of PACKAGE_ORDER: add it")


def _row(entry: str) -> int:
    return next(i for i, row in enumerate(PACKAGE_ORDER) if entry in row)


@cache
def module_imports(module: str) -> frozenset[str]:
    """The package's modules that ``module`` imports (``from vgt7sim import gl`` is ``vgt7sim.gl``, not the root)."""
    mods = modules()
    found: set[str] = set()
    for node in ast.walk(ast.parse(mods[module].read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level:
            names = [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        found |= {_target(n) for n in names if n.split(".")[0] == "vgt7sim"}
    found.discard(module)
    return frozenset(f for f in found if f in mods)


def order_violations(graph: dict[str, frozenset[str]]) -> list[str]:
    out = []
    for m, targets in graph.items():
        src = _package(m)
        for t in targets:
            dst = _package(t)
            if dst == src or _row(dst) < _row(src) or (_row(dst) == _row(src) in MUTUAL_ROWS):
                continue
            out.append(f"{m} imports {t} ({dst} is not below {src})")
    return sorted(out)


def test_the_package_order_is_held() -> None:
    assert not order_violations({m: module_imports(m) for m in modules()})


def test_the_package_order_check_finds_an_upward_import() -> None:
    """The checker itself: a planted import of sim from hardware, of calibration from analysis (a package-level
    cycle has one such edge) is named."""
    assert order_violations({"vgt7sim.hardware.part": frozenset({"vgt7sim.sim.plant"})}) == [
        "vgt7sim.hardware.part imports vgt7sim.sim.plant (vgt7sim.sim is not below vgt7sim.hardware)"]
    assert order_violations({"vgt7sim.analysis.stability": frozenset({"vgt7sim.calibration.model"})})
    assert not order_violations({"vgt7sim.sim.loop": frozenset({"vgt7sim.hardware.part", "vgt7sim.sim.plant"})})


def test_import_vgt7sim_exports_the_workflow() -> None:
    import vgt7sim

    for name in ("RunSpec", "run", "load_run", "Controller", "Observation", "Action", "Setup", "Option", "Task",
                 "ForceModel", "Sensor", "Actuator", "Hardware", "DynamicsModel", "Plant", "plan", "JointPlan",
                 "ik_solve", "case_study", "load_task", "load_hardware", "summarize"):
        assert name in vgt7sim.__all__ and getattr(vgt7sim, name) is not None, name
    assert not hasattr(vgt7sim, "solve_ik")  # one IK entry point


def private_imports(module: str) -> list[str]:
    """The private names (``_x``) that ``module`` imports from a module of another package of vgt7sim."""
    out = []
    src = _package(module)
    for node in ast.walk(ast.parse(modules()[module].read_text())):
        if isinstance(node, ast.ImportFrom) and not node.level and (node.module or "").startswith("vgt7sim"):
            target = _target(node.module)
            if target in modules() and _package(target) != src:
                out += [f"{module} imports {a.name} from {node.module}" for a in node.names
                        if a.name.startswith("_") and not a.name.startswith("__")]
    return out


def test_no_module_imports_a_private_name_of_another_package() -> None:
    offenders = [x for m in modules() for x in private_imports(m)]
    assert not offenders, offenders


def test_a_process_the_tests_start_imports_this_vgt7sim(tmp_path) -> None:
    """A command the tests run from another folder imports the tree under test (conftest's PYTHONPATH), not an
    installed copy beside it: its numba caches are this tree's, and so is its code."""
    import vgt7sim

    done = subprocess.run([sys.executable, "-c", "import vgt7sim; print(vgt7sim.__file__)"], cwd=tmp_path,
                          capture_output=True, text=True, check=True)
    assert Path(done.stdout.strip()).resolve() == Path(vgt7sim.__file__).resolve()
