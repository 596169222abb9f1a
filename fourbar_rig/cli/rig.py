"""``fourbar-rig rig``: the main job -- simulate, record and compare on a shipped preset.

Starts the recorder node and the sim node as separate processes on an isolated, localhost-only
ROS 2 domain (as `ros2 launch fourbar_rig fourbar_rig.launch.py` would on a ROS install), lets
the rig run for ``--duration`` seconds at real time, stops the recorder with SIGINT (it
finishes the bag), then scores the recording against the model offline (the compare node's
engine) and prints where the bag, the report and the plot went.

With ``--foxglove`` the sim node also serves the live Foxglove view (fourbar_rig.live) on
``--foxglove-host``:``--foxglove-port`` (127.0.0.1:8765) and a compare node scores the run live,
so the view has its scores; the port is checked before any process starts.
"""

__all__ = ['register', 'run_rig']

import argparse
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fourbar_rig.errors import FourbarError


def _node_command(name):
    """The installed executable lib/fourbar_rig/<name> found through the ament index (what
    `ros2 run` runs), else the module."""
    try:
        from ament_index_python.packages import get_package_prefix
        exe = Path(get_package_prefix('fourbar_rig')) / 'lib' / 'fourbar_rig' / name
    except ImportError:     # no ament_index_python: run the module
        return [sys.executable, '-m', f'fourbar_rig.nodes.{name}']
    except LookupError:     # PackageNotFoundError (a KeyError): not in AMENT_PREFIX_PATH
        return [sys.executable, '-m', f'fourbar_rig.nodes.{name}']
    if exe.is_file() and os.access(exe, os.X_OK):
        return [sys.executable, str(exe)]
    return [sys.executable, '-m', f'fourbar_rig.nodes.{name}']


def _environment(domain):
    env = dict(os.environ)
    env.setdefault('ROS_DOMAIN_ID', str(domain))
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_LOCALHOST_ONLY', '1')
    env.setdefault('OPENBLAS_NUM_THREADS', '1')
    env.setdefault('MPLBACKEND', 'Agg')
    return env


def run_rig(config: str = 'steel_realistic', duration: float = 6.0,
            out: str | os.PathLike[str] | None = None, domain: int | None = None,
            log: Callable[[str], object] = print,
            foxglove: tuple[str, int] | None = None
            ) -> tuple[Path, str | None, str | None, dict[str, Any]]:
    """Run the rig; returns (bag dir, report json, overlay png, report dict).  foxglove: None,
    or (host, port) of the live view."""
    from fourbar_rig.cli.compare import compare_files
    from fourbar_rig.comparison.report import summary_lines
    from fourbar_rig.comparison.input_map import InputMap
    from fourbar_rig.config import load_config
    cfg = load_config(config)                             # bad config: one error, no processes
    # the measured channels: after the instrumentation chain if the preset has one, else the
    # model's gauges (an ideal rig)
    imap = InputMap() if cfg.instrumentation is not None else InputMap(
        gauges_topic='/fourbar/gauges')
    if duration <= 0:
        raise FourbarError(f'duration = {duration!r} s must be positive')
    live = []
    if foxglove is not None:
        from fourbar_rig.live.settings import check_port, layout_path, live_settings
        ls = live_settings(foxglove[1], foxglove[0])
        check_port(ls.host, ls.port)                      # in use / not allowed: no processes
        live = ['-p', f'foxglove_port:={ls.port}', '-p', f'foxglove_host:={ls.host}']
    out = Path(out or time.strftime('rig-run-%Y%m%d-%H%M%S')).resolve()
    if out.exists():
        raise FourbarError(f'output directory {out} exists already')
    out.mkdir(parents=True)
    bag = out / 'bag'
    env = _environment(domain if domain is not None else 40 + os.getpid() % 50)
    names = ('recorder_node', 'sim_node') + (('compare_node',) if live else ())
    logs = {n: open(out / f'{n}.log', 'w') for n in names}
    rec = subprocess.Popen(_node_command('recorder_node') + [
        '--ros-args', '-p', f'output_dir:={bag}', '-p', 'topic_prefix:=/fourbar'],
        env=env, stdout=logs['recorder_node'], stderr=subprocess.STDOUT)
    sim = cmp = None
    try:
        log(f'rig: {config}, {duration:g} s at real time (logs in {out})')
        if live:
            cmp = subprocess.Popen(_node_command('compare_node') + [
                '--ros-args', '-p', f'rig_config:={config}', '-p',
                f'gauges_topic:={imap.gauges_topic}', '-p', f'report_dir:={out / "live_report"}'],
                env=env, stdout=logs['compare_node'], stderr=subprocess.STDOUT)
            log(f'live view: ws://{ls.host}:{ls.port} -- in Foxglove: Open connection, Foxglove '
                f'WebSocket, that URL; layout: Import from file {layout_path()}')
        sim = subprocess.Popen(_node_command('sim_node') + [
            '--ros-args', '-p', f'rig_config:={config}', '-p', f'duration_s:={duration}',
            '-p', 'real_time_factor:=1.0', '-p', 'wait_for_subscribers:=1'] + live,
            env=env, stdout=logs['sim_node'], stderr=subprocess.STDOUT)
        rc = sim.wait(timeout=duration + 60)
        if rc != 0:
            raise FourbarError(f'sim_node exited with status {rc}; see {out / "sim_node.log"}')
        time.sleep(1.0)                                   # last messages into the recorder
    finally:
        if sim is not None and sim.poll() is None:
            sim.send_signal(signal.SIGINT)
            sim.wait(timeout=10)
        for proc in (rec, cmp):
            if proc is None:
                continue
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
        for fh in logs.values():
            fh.close()
    log(f'bag: {bag}')
    report, jpath, ppath = compare_files(str(bag), config, str(out / 'report'), input_map=imap)
    for line in summary_lines(report):
        log(line)
    log(f'report: {jpath}')
    log(f'overlay: {ppath}')
    return bag, jpath, ppath, report


def cmd_rig(args: argparse.Namespace) -> int:
    run_rig(args.config, args.duration, args.out, args.domain,
            foxglove=(args.foxglove_host, args.foxglove_port) if args.foxglove else None)
    return 0


def register(sub: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    r = sub.add_parser('rig', help='the main job: simulate, record and compare (about 10 s)')
    r.add_argument('--config', default='steel_realistic',
                   help='preset with instrumentation (default steel_realistic)')
    r.add_argument('--duration', type=float, default=6.0, help='seconds of rig time')
    r.add_argument('--out', help='output directory (default rig-run-<date>-<time>)')
    r.add_argument('--domain', type=int, help='ROS_DOMAIN_ID (default: environment or per-process)')
    r.add_argument('--foxglove', action='store_true',
                   help='serve the live Foxglove view (and score the run live for it)')
    r.add_argument('--foxglove-host', default='127.0.0.1',
                   help='address of the live view (default 127.0.0.1; 0.0.0.0 = every interface)')
    r.add_argument('--foxglove-port', type=int, default=8765,
                   help='TCP port of the live view (default 8765)')
    r.set_defaults(func=cmd_rig)
