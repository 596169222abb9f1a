"""The ``fourbar-rig`` command line: offline simulation, modes, material tests, bags, comparison.

Every FourbarError (bad configuration, unassemblable linkage, corrupt bag...) is printed as one
line on stderr with exit status 2; no traceback.
"""

__all__ = ['main']

import argparse
import json
import os
import sys
import time
import warnings
from typing import TextIO

from fourbar_rig.errors import FourbarError


def _progress_bar(total_label='rev'):
    """A tqdm progress callback that only appears on runs longer than a second."""
    from tqdm import tqdm
    state = {}

    def progress(done, total):
        if 'bar' not in state:
            state['bar'] = tqdm(total=total, unit=total_label, delay=1.0, file=sys.stderr,
                                leave=False)
        state['bar'].update(done - state['bar'].n)
        if done >= total:
            state['bar'].close()
    return progress


def _print_summary(res, freqs=None, out=None):
    out = out or sys.stdout
    s = res.summary()
    print(f'rpm {s["rpm"]:g}   ' + ('steady state, periodicity residual '
                                     f'{s["periodicity_residual"]:.2e}' if s['steady_state']
                                     else 'transient from rest, last revolution'), file=out)
    fmt = {'w': (1e3, 'mm'), 'w_rel': (1e3, 'mm'), 'strain': (1e6, 'µε'), 'moment': (1, 'N m')}
    print(f'{"quantity":<16}{"min":>12}{"max":>12}{"peak-peak":>12}  unit', file=out)
    for link in ('coupler', 'rocker'):
        for q, (k, unit) in fmt.items():
            d = s[f'{link}.{q}']
            print(f'{link + "." + q:<16}{d["min"] * k:>12.4f}{d["max"] * k:>12.4f}'
                  f'{d["peak_to_peak"] * k:>12.4f}  {unit}', file=out)
    print(f'{"crank_torque":<16}{s["crank_torque"]["min"]:>12.4f}'
          f'{s["crank_torque"]["max"]:>12.4f}{"":>12}  N m', file=out)
    if freqs is not None:
        print('lowest natural frequencies at crank angle 0 [Hz]: '
              + ', '.join(f'{f:.2f}' for f in freqs), file=out)


def cmd_simulate(args: argparse.Namespace) -> int:
    if args.mcap is not None or args.duration is not None:
        return _simulate_bag(args)
    from fourbar_rig.config import load_config
    from fourbar_rig.physics.modes import natural_frequencies
    from fourbar_rig.physics.simulation import Simulation
    cfg = load_config(args.config)
    if args.rpm is not None:
        cfg = cfg.with_overrides(rpm=args.rpm)
    sim = Simulation(cfg, elements=args.elements, progress=_progress_bar())
    t0 = time.perf_counter()
    res = sim.steady_state() if args.steady_state else sim.transient(args.revolutions)
    wall = time.perf_counter() - t0
    freqs = natural_frequencies(sim.model, [0.0], cfg.rpm, count=4)[0]
    _print_summary(res, freqs)
    print(f'{len(res.t) - 1} steps in {wall:.3f} s wall '
          f'({(res.t[-1] - res.t[0]) / wall:.1f}x real time)')
    if args.csv:
        res.to_csv(args.csv)
        print(f'time series: {args.csv}')
    if args.json:
        summary = res.summary()
        summary['natural_frequencies_hz'] = [float(f) for f in freqs]
        summary['config'] = cfg.name
        with open(args.json, 'w') as fh:
            json.dump(summary, fh, indent=2)
        print(f'summary: {args.json}')
    if args.plot:
        from fourbar_rig.physics.plots import plot_response
        plot_response(res, title=f'{cfg.name}: {res.rpm:g} RPM, '
                      + ('steady state' if res.steady else 'last revolution from rest')
                      ).savefig(args.plot)
        print(f'plot: {args.plot}')
    return 0


def _simulate_bag(args):
    """``simulate CONFIG --duration S --mcap DIR``: the sim node's topics as a bag, offline."""
    from fourbar_rig.config import load_config
    from fourbar_rig.realtime.offline_bag import generate_bag
    if args.mcap is None or args.duration is None:
        raise FourbarError('--duration S and --mcap DIR go together (a bag of S seconds)')
    if args.steady_state or args.revolutions is not None or args.elements is not None \
            or args.csv or args.plot or args.json:
        raise FourbarError('--mcap takes --duration, --rpm, --sample-rate, --start-time-ns '
                           'only (the sim node\'s run: steady state, the preset\'s mesh)')
    if os.path.exists(args.mcap):
        raise FourbarError(f'--mcap {args.mcap}: exists already (a bag is never overwritten)')
    cfg = load_config(args.config)
    params = {'rig_config': args.config}
    if args.rpm is not None:
        params['rpm'] = args.rpm
    if args.sample_rate is not None:
        params['sample_rate_hz'] = args.sample_rate
    bar = _progress_bar('s')
    out = generate_bag(cfg, args.mcap, args.duration, params, args.start_time_ns,
                       progress=lambda done, total: bar(round(done, 6), round(total, 6)))
    n = sum(out.counts.values())
    print(f'{cfg.name}: {out.duration_s:g} s of the rig, {n} messages in {out.wall_s:.2f} s '
          f'({out.duration_s / max(out.wall_s, 1e-9):.1f}x real time)')
    for topic, count in out.counts.items():
        print(f'  {topic:<28}{count:>9}')
    print(f'bag: {os.path.abspath(args.mcap)}')
    return 0


def cmd_modes(args: argparse.Namespace) -> int:
    import numpy as np

    from fourbar_rig.config import load_config
    from fourbar_rig.physics.linkage_fe import FlexibleFourBar
    from fourbar_rig.physics.modes import natural_frequencies
    cfg = load_config(args.config)
    model = FlexibleFourBar(cfg, args.elements)
    deg = np.linspace(0.0, 360.0, args.angles, endpoint=False)
    freqs = natural_frequencies(model, np.radians(deg), 0.0 if args.unloaded else cfg.rpm,
                                count=args.count)
    print('crank_deg  ' + '  '.join(f'f{i + 1}_Hz'.rjust(9) for i in range(freqs.shape[1])))
    for d, f in zip(deg, freqs):
        print(f'{d:9.1f}  ' + '  '.join(f'{x:9.3f}' for x in f))
    if args.plot:
        from fourbar_rig.physics.plots import plot_modes
        plot_modes(deg, freqs, f'{cfg.name}: instantaneous structure').savefig(args.plot)
        print(f'plot: {args.plot}')
    return 0


def cmd_composite_study(args: argparse.Namespace) -> int:
    from fourbar_rig.lab.composite_study import viscoelastic_vs_elastic
    from fourbar_rig.lab.plots import plot_study
    rows = viscoelastic_vs_elastic(args.presets, args.quantity)
    k = 1e3 if args.quantity in ('w', 'w_rel') else 1e6
    unit = 'mm' if args.quantity in ('w', 'w_rel') else 'µε'
    print(f'{"preset":<20}{"link":<9}{"p-p visco":>11}{"p-p elastic":>13}{"ratio":>8}'
          f'{"max diff":>10}  [{unit}]')
    for r in rows:
        for link, st in r['stats'].items():
            print(f'{r["preset"]:<20}{link:<9}{st["peak_to_peak_viscoelastic"] * k:>11.4f}'
                  f'{st["peak_to_peak_elastic"] * k:>13.4f}{st["ratio"]:>8.3f}'
                  f'{st["max_difference"] * k:>10.4f}')
    moduli = rows[0]['moduli'] if rows else {}
    print('effective moduli (tangent of the 0.5 s ramp): '
          + ', '.join(f'{n} {E / 6894.757293168:.4g} psi' for n, E in moduli.items()))
    if args.plot:
        plot_study(rows, args.quantity).savefig(args.plot)
        print(f'plot: {args.plot}')
    if args.json:
        with open(args.json, 'w') as fh:
            json.dump([{k2: v for k2, v in r.items() if k2 in ('preset', 'rpm', 'moduli', 'stats')}
                       for r in rows], fh, indent=2)
        print(f'summary: {args.json}')
    return 0


def cmd_presets(args: argparse.Namespace) -> int:
    from fourbar_rig.config import preset_names, preset_path
    for name in preset_names():
        print(f'{name:<28}{preset_path(name)}')
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='fourbar-rig', description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest='command', required=True)

    s = sub.add_parser('simulate', help='offline simulation of a rig configuration')
    s.add_argument('config', help='preset name or YAML path')
    s.add_argument('--rpm', type=float, help='crank speed [RPM] (default: the config)')
    g = s.add_mutually_exclusive_group()
    g.add_argument('--revolutions', type=int, help='revolutions from rest (default: config)')
    g.add_argument('--steady-state', action='store_true', help='periodic steady state')
    s.add_argument('--elements', type=int, help='elements on each free span')
    s.add_argument('--csv', help='write the time series (units in the header)')
    s.add_argument('--plot', help='write a PNG of the response against crank angle')
    s.add_argument('--json', help='write the summary as JSON')
    s.add_argument('--duration', type=float, help='with --mcap: seconds of the rig [s]')
    s.add_argument('--mcap', metavar='DIR', help="write the sim node's topics to the bag "
                   'directory DIR as the recorder would, as fast as the model runs')
    s.add_argument('--sample-rate', type=float, help='with --mcap: acquisition rate [Hz] '
                   '(default the sim node\'s, 2751.2)')
    s.add_argument('--start-time-ns', type=int, help='with --mcap: stamp of the first sample '
                   '[ns since the epoch] (default now)')
    s.set_defaults(func=cmd_simulate)

    m = sub.add_parser('modes', help='natural frequencies against crank angle')
    m.add_argument('config')
    m.add_argument('--angles', type=int, default=12, help='crank angles over a revolution')
    m.add_argument('--count', type=int, default=6, help='frequencies per angle')
    m.add_argument('--elements', type=int)
    m.add_argument('--unloaded', action='store_true', help='no geometric stiffness')
    m.add_argument('--plot')
    m.set_defaults(func=cmd_modes)

    cs = sub.add_parser('composite-study', help="the thesis' question: viscoelastic against "
                        'elastic at the effective modulus, at the composite speeds')
    cs.add_argument('--presets', nargs='+', default=['composite_205rpm', 'composite_255rpm',
                                                     'composite_280rpm', 'composite_297rpm'])
    cs.add_argument('--quantity', default='w', choices=['w', 'w_rel', 'strain'])
    cs.add_argument('--plot')
    cs.add_argument('--json')
    cs.set_defaults(func=cmd_composite_study)

    pr = sub.add_parser('presets', help='list the shipped rig configurations')
    pr.set_defaults(func=cmd_presets)
    for register in _EXTENSIONS:
        register(sub)
    return p


from fourbar_rig.bag.play_options import split_ros_args  # noqa: E402
from fourbar_rig.cli.bag import register as _register_bag  # noqa: E402
from fourbar_rig.cli.compare import register_compare as _register_compare  # noqa: E402
from fourbar_rig.cli.material import register as _register_material  # noqa: E402
from fourbar_rig.cli.rig import register as _register_rig  # noqa: E402
from fourbar_rig.cli.studies import register as _register_studies  # noqa: E402

_EXTENSIONS = [_register_rig, _register_material, _register_bag, _register_compare,
               _register_studies]


def _one_line_warning(message: Warning | str, category: type[Warning], filename: str,
                      lineno: int, file: TextIO | None = None, line: str | None = None) -> None:
    """Warnings (range of validity, long runs, library notices) as one line on stderr."""
    text = ' '.join(str(message).split())
    print(f'fourbar-rig: warning: {text}', file=file or sys.stderr)


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault('MPLBACKEND', 'Agg')
    warnings.showwarning = _one_line_warning
    argv, ros_args = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    args = parser.parse_args(argv)
    if ros_args and args.command != 'play':
        parser.error('--ros-args only goes with play')
    args.ros_args = ros_args
    try:
        code = args.func(args)
        sys.stdout.flush()           # a closed pipe shows here, not at interpreter exit
        return code
    except BrokenPipeError:
        # the reader went away (`fourbar-rig bag info BAG | head`): a normal end, not an
        # error; stdout goes to /dev/null so the interpreter's final flush stays silent
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except FourbarError as exc:
        print(f'fourbar-rig: error: {" ".join(str(exc).split())}', file=sys.stderr)
        return 2
    except OSError as exc:
        print(f'fourbar-rig: error: {exc.filename or ""}: {exc.strerror or exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
