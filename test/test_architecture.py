"""One direction of imports: the ROS-free core (fourbar_rig/*.py) never imports rclpy or the
nodes, so it runs in a notebook without ROS; the nodes import the core."""
import ast
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / 'fourbar_rig'
CORE = sorted(p for p in PKG.glob('*.py') if p.name != '__init__.py')


def test_core_modules_import_without_rclpy():
    names = [f'fourbar_rig.{p.stem}' for p in CORE]
    code = ('import importlib, sys\n'
            f'for n in {names!r}: importlib.import_module(n)\n'
            'bad = sorted(m for m in sys.modules if m.split(".")[0] in '
            '("rclpy", "rosidl_runtime_py", "std_msgs", "sensor_msgs") or m.startswith("fourbar_rig.nodes"))\n'
            'print(bad); sys.exit(1 if bad else 0)')
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120,
                       cwd=PKG.parent)
    assert p.returncode == 0, p.stdout + p.stderr
    assert len(names) > 30


def test_no_core_module_names_the_nodes_or_rclpy():
    """The command-line front ends (cli.py, *_cli.py) may start a node from inside a command
    (`fourbar-rig play`), never at import; every other module not at all."""
    for path in CORE:
        tree = ast.parse(path.read_text())
        front_end = path.name == 'cli.py' or path.name.endswith('_cli.py')
        for node in (tree.body if front_end else ast.walk(tree)):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                mods = [('.' * node.level) + (node.module or '')]
            else:
                continue
            for m in mods:
                assert not m.lstrip('.').startswith(('rclpy', 'nodes')), (path.name, m)
                assert 'fourbar_rig.nodes' not in m, (path.name, m)
