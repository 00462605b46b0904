"""The package's shape: layers that import only downwards, no cycles, small modules, settings written once.

The layers, bottom to top: util, physics, envs, control, train, studies, deploy; the top-level
``fluidroll_env/__init__.py`` sits above them all. Every import inside the package (also
those inside functions and ``TYPE_CHECKING`` blocks) is read from the source with ``ast``.
"""

from __future__ import annotations

import ast
import os

import pytest

import fluidroll_env
from fluidroll_env import EnvSettings

PACKAGE_DIR = os.path.dirname(fluidroll_env.__file__)
LAYERS = ("util", "physics", "envs", "control", "train", "studies", "deploy")
MAX_LINES = 600


def _modules() -> dict[str, str]:
    """Dotted module name → path, for every .py file of the package."""
    out = {}
    for folder, _, files in os.walk(PACKAGE_DIR):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                rel = os.path.relpath(path, os.path.dirname(PACKAGE_DIR))[:-3].replace(os.sep, ".")
                out[rel[: -len(".__init__")] if rel.endswith(".__init__") else rel] = path
    return out


MODULES = _modules()


def _is_package(module: str) -> bool:
    return MODULES[module].endswith("__init__.py")


def _imports(module: str) -> list[tuple[str, list[str], int]]:
    """``(imported module, imported names, line)`` for every import statement of ``module``."""
    tree = ast.parse(open(MODULES[module], encoding="utf-8").read())
    package = module if _is_package(module) else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(alias.name, [], node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            names = [alias.name for alias in node.names]
            # `from .pkg import module` imports a module, not a name of the package.
            submodules = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
            out += [(s, [], node.lineno) for s in submodules]
            rest = [n for n in names if f"{target}.{n}" not in MODULES]
            if rest or not submodules:
                out.append((target, rest, node.lineno))
    return [(t, n, line) for t, n, line in out if t == "fluidroll_env" or t.startswith("fluidroll_env.")]


def _layer(module: str) -> int:
    parts = module.split(".")
    return len(LAYERS) if len(parts) == 1 else LAYERS.index(parts[1])


def test_every_module_belongs_to_a_layer():
    strays = [m for m in MODULES if m.count(".") >= 1 and m.split(".")[1] not in LAYERS]
    assert not strays, f"modules outside the layers {LAYERS}: {strays}"


def test_imports_only_go_down_the_layers():
    upward = []
    for module in MODULES:
        for target, _, line in _imports(module):
            if target == "fluidroll_env" and module != "fluidroll_env":
                upward.append(f"{module}:{line} imports the top-level package")
            elif target in MODULES and _layer(target) > _layer(module):
                upward.append(f"{module}:{line} imports {target}")
    assert not upward, "imports up the layers:\n" + "\n".join(upward)


def test_the_import_graph_has_no_cycle():
    graph = {m: sorted({t for t, _, _ in _imports(m) if t in MODULES and t != m}) for m in MODULES}
    # A package's __init__ importing its own submodules is how a package is built, not a cycle.
    state: dict[str, int] = {}
    cycles = []

    def visit(node, path):
        state[node] = 1
        for nxt in graph[node]:
            if nxt.startswith(node + ".") and _is_package(node):
                continue
            if state.get(nxt) == 1:
                cycles.append(path[path.index(nxt):] + [nxt] if nxt in path else path + [nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_private_name_crosses_a_module():
    crossings = []
    for module in MODULES:
        for target, names, line in _imports(module):
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            if private and target != module:
                crossings.append(f"{module}:{line} imports {private} from {target}")
    assert not crossings, "\n".join(crossings)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_is_over_600_lines(module):
    with open(MODULES[module], encoding="utf-8") as f:
        lines = sum(1 for _ in f)
    assert lines <= MAX_LINES, f"{MODULES[module]} has {lines} lines"


def test_env_setting_defaults_are_written_only_in_the_settings():
    """Outside physics/settings.py no signature, call or assignment spells out the default of an env setting.

    (A deliberate other value, e.g. the paper study's ``reset_noise_scale=0.0``, is not a default.)
    """
    defaults = {name: getattr(EnvSettings(), name) for name in EnvSettings.field_names()}
    names = {name for name, value in defaults.items() if isinstance(value, (int, float, str))}

    def is_default(name, node):
        return isinstance(node, ast.Constant) and node.value is not None and node.value == defaults[name]

    found = []
    for module, path in MODULES.items():
        if module == "fluidroll_env.physics.settings":
            continue
        tree = ast.parse(open(path, encoding="utf-8").read())
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                args = node.args
                positional = args.posonlyargs + args.args
                pairs = list(zip(positional[len(positional) - len(args.defaults):], args.defaults))
                pairs += [(a, d) for a, d in zip(args.kwonlyargs, args.kw_defaults) if d is not None]
                for arg, default in pairs:
                    if arg.arg in names and is_default(arg.arg, default):
                        found.append(f"{module}:{node.lineno} {node.name}({arg.arg}={default.value!r})")
            elif isinstance(node, ast.Assign):
                for target in node.targets:
                    name = getattr(target, "attr", getattr(target, "id", None))
                    if name in names and is_default(name, node.value):
                        found.append(f"{module}:{node.lineno} assigns {name} = {node.value.value!r}")
            elif isinstance(node, ast.Call):
                for kw in node.keywords:
                    if kw.arg in names and is_default(kw.arg, kw.value):
                        found.append(f"{module}:{node.lineno} call with {kw.arg}={kw.value.value!r}")
    assert not found, "env setting defaults written outside EnvSettings:\n" + "\n".join(found)


def test_every_kernel_parameter_is_read_by_a_kernel():
    from fluidroll_env.physics import kernel_parameters

    constants = [n for n in vars(kernel_parameters) if n.startswith("P_")]
    assert len(constants) == kernel_parameters.N_KERNEL_PARAMETERS
    assert sorted(getattr(kernel_parameters, n) for n in constants) == list(range(len(constants)))
    readers = ""
    for module, path in MODULES.items():
        if module.startswith("fluidroll_env.physics.") and module != "fluidroll_env.physics.kernel_parameters":
            readers += open(path, encoding="utf-8").read()
    unread = [n for n in constants if f"[{n}]" not in readers and f", {n}]" not in readers]
    assert not unread, f"kernel parameter entries no kernel reads: {unread}"
