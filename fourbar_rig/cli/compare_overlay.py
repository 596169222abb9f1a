"""The second half of ``fourbar-rig compare``: overlay.png and the printed summary, drawn from
the report.json the first half wrote, in a fresh image of the same process.

Why a second image: the scores need the model (NumPy and SciPy, whose import alone loads
~30 MiB, half of it NumPy's test, random and f2py modules pulled in by SciPy's array-API layer)
and the figure needs matplotlib (~30 MiB imported, ~8 MiB to draw and write the PNG). In one
image both stay resident to the end: 97 MiB at the peak for a 10,000-sample CSV (105-108 MiB
with the figure built beside the comparison), around issue 11's 100 MB. So :func:`fourbar_rig.cli.compare.cmd_compare` writes report.json, flushes its
output and replaces its own image with this module (``os.execv``: same process id, same
stdout and stderr, the exit status is this module's), which loads NumPy and matplotlib only.
The two halves are never resident together (72 MiB at the peak); the cost is a second
interpreter start and NumPy import (0.25-0.6 s on the session-5 machine). README "Comparison", bench/bench_metrics.py for the figures.

Usage (what cmd_compare runs; not a user command)::

    python -m fourbar_rig.cli.compare_overlay REPORT_JSON OVERLAY_PNG EXIT_STATUS

Prints the summary, writes the PNG, prints ``report: REPORT_JSON`` and ``overlay:
OVERLAY_PNG`` and exits with EXIT_STATUS (0, or 1 when no revolution was scored); a report it
cannot read or a PNG it cannot write: one line on stderr, exit 2 (report.json stays as
written).
"""

__all__ = ['main']

import json
import os
import sys
import warnings

from fourbar_rig.comparison.summary import summary_lines


def _reason(exc: Exception) -> str:
    return getattr(exc, 'strerror', None) or f'{type(exc).__name__}: {exc}'


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 3 or args[2] not in ('0', '1'):
        print('usage: python -m fourbar_rig.cli.compare_overlay REPORT_JSON OVERLAY_PNG 0|1',
              file=sys.stderr)
        return 2
    jpath, ppath, status = args[0], args[1], int(args[2])
    try:
        with open(jpath, encoding='utf-8') as fh:
            report = json.load(fh)
        lines = summary_lines(report)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        print(f'fourbar-rig: error: cannot read the report {jpath}: {_reason(exc)}',
              file=sys.stderr)
        return 2
    try:
        for line in lines:
            print(line)
        sys.stdout.flush()
        from fourbar_rig.comparison.plots import overlay_figure
        try:
            overlay_figure(report).savefig(ppath)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            print(f'fourbar-rig: error: cannot write the overlay {ppath}: {_reason(exc)}',
                  file=sys.stderr)
            return 2
        print(f'report: {jpath}')
        print(f'overlay: {ppath}')
        sys.stdout.flush()
    except BrokenPipeError:     # the reader went away (`... | head`): a normal end
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return status


if __name__ == '__main__':           # the exec'd image: the CLI's headless backend and warnings
    os.environ.setdefault('MPLBACKEND', 'Agg')
    warnings.showwarning = lambda message, *_a, **_k: print(
        f'fourbar-rig: warning: {" ".join(str(message).split())}', file=sys.stderr)
    sys.exit(main())
