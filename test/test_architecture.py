"""The layout is the design, and this test holds it (the only place it is checked):

* the core (every subpackage but ``nodes``) imports neither rclpy nor the nodes, so it runs in a
  notebook without ROS; the nodes import the core, never the other way round, and never the
  command line (a front end beside them, not beneath them);
* the import graph of the package's modules has no cycle, and every import of another
  fourbar_rig module stands at the top of its module (no late imports hiding the graph), except
  the command line's, which imports a subcommand's heavy machinery only when it runs, the
  numba-compiled co-rotational kernels (``LAZY``), imported when a nonlinear model first runs,
  and the banded revolution (SciPy's band LU), imported when a mesh too large for dense maps
  steps one;
* no module imports another module's private names;
* no computational module imports a drawing library: plots live in ``plots.py`` modules and
  return a figure (matplotlib) or an image (the comparison's overlay, Pillow, drawn by
  ``comparison/raster_axes.py``); only the CLI and the nodes save them; scoring a comparison and
  writing its JSON report (what ``fourbar-rig compare`` does before its PNG) loads neither
  matplotlib, Pillow nor scipy.signal, and the whole command never loads matplotlib.
"""
import ast
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / 'fourbar_rig'
ALL = sorted(PKG.rglob('*.py'))
CORE = [p for p in ALL if 'nodes' not in p.relative_to(PKG).parts]
# the late imports outside the CLI, with their reasons: numba costs ~0.2 s and ~67 MiB at
# import; SciPy (the band LU of the banded revolution) ~0.3 s, and the steady state needs none
LAZY = {('physics/nonlinear.py', 'fourbar_rig.physics'): {'corotational', 'nonlinear_kernels'},
        ('physics/simulation.py', 'fourbar_rig.physics'): {'banded'}}
ROS = ('rclpy', 'rosidl_runtime_py', 'std_msgs', 'sensor_msgs', 'rosgraph_msgs', 'builtin_interfaces')


def assert_runs(code):
    """Run ``code`` in a fresh interpreter (nothing imported yet); it must exit 0."""
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120,
                       cwd=PKG.parent)
    assert p.returncode == 0, p.stdout + p.stderr


def module_name(path):
    parts = list(path.relative_to(PKG.parent).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def imports(path, top_level_only=False):
    """(module imported, imported names, line, at top level) of every import in ``path``."""
    tree = ast.parse(path.read_text())
    top = set(map(id, tree.body))
    typing_only = set()
    for node in tree.body:      # `if TYPE_CHECKING:` imports never run: annotations only
        if isinstance(node, ast.If) and getattr(node.test, 'id', '') == 'TYPE_CHECKING':
            top |= set(map(id, node.body))
            for sub in node.body:
                typing_only.add(id(sub))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            if id(node) in typing_only:
                continue
            out += [(a.name, [], node.lineno, id(node) in top) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if id(node) in typing_only:
                continue
            base = node.module or ''
            if node.level:
                pkg = module_name(path).split('.')
                if path.name != '__init__.py':
                    pkg = pkg[:-1]
                pkg = pkg[:len(pkg) - node.level + 1]
                base = '.'.join(pkg + ([base] if base else []))
            out.append((base, [a.name for a in node.names], node.lineno, id(node) in top))
    return out


def test_core_modules_import_without_rclpy():
    names = [module_name(p) for p in CORE]
    code = ('import importlib, sys\n'
            f'for n in {names!r}: importlib.import_module(n)\n'
            f'bad = sorted(m for m in sys.modules if m.split(".")[0] in {ROS!r} '
            'or m.startswith("fourbar_rig.nodes"))\n'
            'print(bad); sys.exit(1 if bad else 0)')
    assert_runs(code)
    assert len(names) > 50


def test_the_comparison_up_to_its_json_report_loads_no_plotting_or_signal_library():
    """`fourbar-rig compare` imports the plots module only to write the PNG (issue 11: the
    whole process within 1.5 s); scipy.signal alone cost a fresh process ~0.3 s."""
    code = ('import sys\n'
            'import fourbar_rig.comparison.report, fourbar_rig.comparison.inputs\n'
            'import fourbar_rig.comparison.parameters, fourbar_rig.cli.compare\n'
            'bad = sorted(m for m in sys.modules if m.split(".")[0] in ("matplotlib", "PIL")\n'
            '             or m.startswith("scipy.signal"))\n'
            'print(bad); sys.exit(1 if bad else 0)')
    assert_runs(code)


def test_a_csv_comparison_reads_its_csv_without_the_mcap_library(tmp_path):
    """`fourbar-rig compare run.csv` never loads the MCAP reader (issue 11: ~1 MiB of a process
    budgeted at 100 MB); an MCAP recording still goes through it."""
    csv = tmp_path / 'run.csv'
    csv.write_text('time_s,coupler,rocker,trigger\n' + ''.join(
        f'{k * 0.01},{1e-6 * k},{-1e-6 * k},{int(k % 4 == 1)}\n' for k in range(12)))
    code = ('import sys\n'
            'from fourbar_rig.cli.compare import _read\n'
            'from fourbar_rig.comparison.input_map import InputMap\n'
            'import fourbar_rig.comparison.engine, fourbar_rig.comparison.report\n'
            f'rec = _read({str(csv)!r}, None, InputMap())\n'
            'assert rec.triggers_s.tolist() == [0.01, 0.05, 0.09], rec.triggers_s\n'
            'bad = sorted(m for m in sys.modules if m.split(".")[0] == "mcap"\n'
            '             or m == "fourbar_rig.bag.reader")\n'
            'print(bad); sys.exit(1 if bad else 0)')
    assert_runs(code)


def test_only_the_compiled_kernels_import_numba():
    """numba (~0.2 s, ~67 MiB) loads when a nonlinear model runs, not with any other module."""
    names = [module_name(p) for p in ALL if p.stem not in ('corotational', 'nonlinear_kernels')]
    code = ('import importlib, sys\n'
            f'for n in {names!r}: importlib.import_module(n)\n'
            'sys.exit(1 if "numba" in sys.modules else 0)')
    assert_runs(code)
    assert any(n.endswith('physics.nonlinear') for n in names)


def test_no_core_module_names_the_nodes_or_rclpy():
    """The command line may start a node from inside a command (`fourbar-rig play`), never at
    import; every other core module not at all."""
    for path in CORE:
        front_end = path.parent.name == 'cli'
        for mod, _, line, top in imports(path):
            if front_end and not top:
                continue
            assert not mod.startswith(ROS), (path, line, mod)
            assert not mod.startswith('fourbar_rig.nodes'), (path, line, mod)


def test_nodes_do_not_import_the_command_line():
    nodes = [p for p in ALL if 'nodes' in p.relative_to(PKG).parts]
    assert len(nodes) > 5
    for path in nodes:
        for mod, _, line, _ in imports(path):
            assert not mod.startswith('fourbar_rig.cli'), f'{path}:{line}: imports {mod}'


def test_package_imports_are_at_top_level_and_acyclic():
    graph = {}
    for path in ALL:
        name = module_name(path)
        deps = set()
        for mod, names, line, top in imports(path):
            if not mod.startswith('fourbar_rig'):
                continue
            if not top:
                lazy = LAZY.get((str(path.relative_to(PKG)), mod))
                assert path.parent.name == 'cli' or (lazy and set(names) <= lazy), \
                    f'{path}:{line}: late import of {mod}'
                if not lazy:
                    continue                # the CLI's: above everything, no cycle possible
            targets = [f'{mod}.{n}' for n in names if (PKG.parent / f'{mod}.{n}'.replace('.', '/')).with_suffix('.py').exists()
                       or (PKG.parent / f'{mod}.{n}'.replace('.', '/')).is_dir()]
            deps.update(targets or [mod])
        graph[name] = {d for d in deps if d != name and d != 'fourbar_rig'}
    state = {}

    def visit(n, stack):
        state[n] = 1
        for d in graph.get(n, ()):
            if state.get(d) == 1:
                raise AssertionError('import cycle: ' + ' -> '.join(stack + [n, d]))
            if d not in state:
                visit(d, stack + [n])
        state[n] = 2
    for n in graph:
        if n not in state:
            visit(n, [])
    assert len(graph) > 50


def test_no_private_names_across_modules():
    for path in ALL:
        for mod, names, line, _ in imports(path):
            private = [n for n in names if n.startswith('_') and not n.startswith('__')]
            assert not private, f'{path}:{line}: imports private {private} from {mod}'
            assert not any(p.startswith('_') for p in mod.split('.')), f'{path}:{line}: {mod}'


def test_drawing_libraries_only_in_plot_modules():
    for path in CORE:
        for mod, _, line, _ in imports(path):
            if mod.split('.')[0] == 'matplotlib':
                assert path.name == 'plots.py', f'{path}:{line}: matplotlib outside a plots module'
            if mod.split('.')[0] == 'PIL':
                assert path.name in ('plots.py', 'raster_axes.py'), \
                    f'{path}:{line}: Pillow outside a plots module'
        assert 'matplotlib.use(' not in path.read_text(), path


def test_the_core_is_laid_out_in_subpackages_named_for_the_design():
    subpackages = {p.name for p in PKG.iterdir() if (p / '__init__.py').exists()}
    assert subpackages >= {'physics', 'materials', 'lab', 'instrumentation', 'realtime', 'bag',
                           'comparison', 'cli', 'nodes'}
    loose = {p.stem for p in PKG.glob('*.py')} - {'__init__'}
    assert loose <= {'config', 'errors', 'units', 'parameters', 'yaml_io'}, loose
    assert not [p for p in ALL if p.stem.endswith('_tests')], 'a *_tests module that is not a test'




def test_every_public_function_and_method_is_annotated():
    """The typed public API: every parameter and the return of each public function and method
    (a name without a leading underscore, in a public class) carries a hint; mypy (`make test`)
    checks them. `__init__` needs no return hint."""
    missing = []
    for path in ALL:
        tree = ast.parse(path.read_text())

        def walk(body, in_class):
            for node in body:
                if isinstance(node, ast.ClassDef) and not node.name.startswith('_'):
                    walk(node.body, True)
                elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    if node.name.startswith('_') and node.name != '__init__':
                        continue
                    args = node.args.posonlyargs + node.args.args + node.args.kwonlyargs
                    if in_class and args and args[0].arg in ('self', 'cls'):
                        args = args[1:]
                    bare = [a.arg for a in args if a.annotation is None]
                    for star in (node.args.vararg, node.args.kwarg):
                        if star is not None and star.annotation is None:
                            bare.append(star.arg)
                    if node.returns is None and node.name != '__init__':
                        bare.append('return')
                    if bare:
                        missing.append(f'{path.relative_to(PKG.parent)}:{node.lineno} '
                                       f'{node.name}: {", ".join(bare)}')
        walk(tree.body, False)
    assert not missing, f'{len(missing)} public functions lack hints:\n' + '\n'.join(missing)
