"""The package as installed and as declared.

After installation (``make install``; skipped with the reason otherwise): the ament index lists
fourbar_rig, the three node executables sit in lib/fourbar_rig and are executable, the presets
and parameter files are in share/fourbar_rig/config, the launch file in share/fourbar_rig/launch.
Always: package.xml is format 3 and declares every third-party module the code imports (scanned
with ast), and the launch file (``launch`` is not on PyPI, so it is parsed, not run) names
executables, parameter files, parameters and presets that exist.
"""
import ast
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
NODES = ('sim_node', 'recorder_node', 'compare_node')
LAUNCH = ROOT / 'launch' / 'fourbar_rig.launch.py'
# import name -> package.xml key (rosdep); pip-only modules must be in requirements.txt instead
ROSDEP = {'rclpy': 'rclpy', 'std_msgs': 'std_msgs', 'sensor_msgs': 'sensor_msgs',
          'rosgraph_msgs': 'rosgraph_msgs', 'builtin_interfaces': 'builtin_interfaces',
          'rcl_interfaces': 'rcl_interfaces', 'ament_index_python': 'ament_index_python',
          'launch': 'launch', 'launch_ros': 'launch_ros', 'numpy': 'python3-numpy',
          'scipy': 'python3-scipy', 'yaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib',
          'PIL': 'python3-pil',
          'tqdm': 'python3-tqdm', 'zstandard': 'python3-zstandard', 'lz4': 'python3-lz4',
          'pytest': 'python3-pytest', 'numba': 'python3-numba', 'dask': 'python3-dask',
          'distributed': 'python3-distributed', 'threadpoolctl': 'python3-threadpoolctl'}
from conftest import installed_prefix  # noqa: E402

PIP_ONLY = {'mcap': 'mcap', 'mcap_ros2': 'mcap-ros2-support', 'rosbags': 'rosbags',
            'foxglove': 'foxglove-sdk'}


def test_installed_layout():
    from ament_index_python.packages import get_packages_with_prefixes
    prefix = installed_prefix()
    assert 'fourbar_rig' in get_packages_with_prefixes()
    for node in NODES:
        exe = prefix / 'lib' / 'fourbar_rig' / node
        assert exe.is_file() and os.access(exe, os.X_OK), f'{exe} missing or not executable'
    share = prefix / 'share' / 'fourbar_rig'
    shipped = {p.name for p in (ROOT / 'config').glob('*.yaml')}
    assert shipped <= {p.name for p in (share / 'config').glob('*.yaml')}
    assert (share / 'package.xml').is_file()
    assert (share / 'launch' / LAUNCH.name).is_file()


def imported_modules(paths):
    """Top-level names of every absolute import in the given Python files."""
    names = set()
    for path in paths:
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names


def declared(tags):
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3'
    return {e.text.strip() for tag in tags for e in root.iter(tag)}


def third_party(names):
    return sorted(n for n in names if n not in sys.stdlib_module_names and n != 'fourbar_rig')


def test_package_xml_declares_every_import():
    code = list((ROOT / 'fourbar_rig').rglob('*.py')) + [LAUNCH] + [
        p for p in (ROOT / 'scripts').iterdir() if p.is_file()]
    runtime = declared(('depend', 'exec_depend'))
    requirements = (ROOT / 'requirements.txt').read_text().lower()
    for name in third_party(imported_modules(code)):
        if name in PIP_ONLY:
            assert PIP_ONLY[name] in requirements, f'{name}: pip-only, not in requirements.txt'
            continue
        assert name in ROSDEP, f'{name} is imported but has no rosdep key in this test\'s table'
        assert ROSDEP[name] in runtime, f'package.xml does not declare {ROSDEP[name]} ({name})'
    tests = declared(('depend', 'exec_depend', 'test_depend'))
    for name in third_party(imported_modules((ROOT / 'test').glob('*.py'))):
        if name in ROSDEP:
            assert ROSDEP[name] in tests, f'package.xml does not declare {ROSDEP[name]} (tests)'


def launch_nodes():
    """(executable, name, literal parameter dicts) of each launch_ros Node in the launch file."""
    tree = ast.parse(LAUNCH.read_text(), str(LAUNCH))
    nodes, defaults = [], {}
    for call in (n for n in ast.walk(tree) if isinstance(n, ast.Call)):
        fname = getattr(call.func, 'id', getattr(call.func, 'attr', None))
        kw = {k.arg: k.value for k in call.keywords}
        if fname == 'Node':
            assert ast.literal_eval(kw['package']) == 'fourbar_rig'
            keys = [set(ast.literal_eval(k) for k in d.keys) for d in kw['parameters'].elts
                    if isinstance(d, ast.Dict)]
            nodes.append((ast.literal_eval(kw['executable']), ast.literal_eval(kw['name']),
                          set().union(*keys)))
        elif fname == 'DeclareLaunchArgument':
            defaults[ast.literal_eval(call.args[0])] = ast.literal_eval(kw['default_value'])
    return nodes, defaults


def node_defaults(executable):
    from fourbar_rig.comparison.parameters import COMPARE_DEFAULTS
    from fourbar_rig.bag.recording import RECORDER_DEFAULTS
    from fourbar_rig.realtime.sim_parameters import SIM_DEFAULTS
    return {'sim_node': SIM_DEFAULTS, 'recorder_node': RECORDER_DEFAULTS,
            'compare_node': COMPARE_DEFAULTS}[executable]


def test_launch_file_names_what_exists():
    from fourbar_rig.config import load_config
    nodes, defaults = launch_nodes()
    assert sorted(e for e, _, _ in nodes) == sorted(NODES)
    setup_py = (ROOT / 'setup.py').read_text()
    for executable, name, inline in nodes:
        assert (ROOT / 'scripts' / executable).is_file() and f"'{executable}'" in setup_py
        params = yaml.safe_load((ROOT / 'config' / f'{executable}_params.yaml').read_text())
        assert list(params) == [name], f'{executable}_params.yaml is not for node {name}'
        keys = set(params[name]['ros__parameters']) | inline
        unknown = keys - set(node_defaults(executable))
        assert not unknown, f'{executable}: unknown parameters {sorted(unknown)}'
        preset = params[name]['ros__parameters'].get('rig_config')
        if preset:
            assert load_config(preset).name == preset
    assert load_config(defaults['rig_config']).name == defaults['rig_config']


def test_every_installed_executable_runs_by_its_full_path_from_any_path():
    """`ros2 run` and a user's shell call lib/fourbar_rig/<node> and bin/fourbar-rig by their
    full path, whatever python3 comes first on PATH (pyenv's, conda's, the system's): the
    executables name the interpreter of their installation, not `/usr/bin/env python3`
    (issue 13 item 5). Here PATH lacks the venv and PYTHONPATH is unset."""
    import subprocess
    prefix = installed_prefix()
    venv_bin = str(Path(sys.executable).parent)
    env = {k: v for k, v in os.environ.items()
           if k not in ('PYTHONPATH', 'PYTHONHOME', 'VIRTUAL_ENV')}
    env['PATH'] = os.pathsep.join(d for d in ('/usr/bin', '/bin') if d != venv_bin)
    procs = {node: subprocess.Popen([str(prefix / 'lib' / 'fourbar_rig' / node), '--ros-args',
                                     '-p', 'not_a_parameter:=1'], env=env, text=True,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for node in NODES}
    cli = subprocess.run([str(prefix / 'bin' / 'fourbar-rig'), 'presets'], env=env,
                         capture_output=True, text=True, timeout=60)
    assert cli.returncode == 0 and 'steel_342rpm' in cli.stdout, cli.stderr
    for node, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        assert 'No module named' not in err, f'{node}: {err}'
        assert proc.returncode == 2 and 'not_a_parameter' in err, f'{node}: {err}'
