"""A sweep's worker process: ``python -m ocp._worker sweep-worker DIR INDEX ...``.

:func:`ocp.sweep` starts one per point, as ``ocp sweep`` starts ``ocp sweep-worker``; the exit
code is the command line's (0 converged, 1 not converged, 2 invalid input, 130 interrupted).
"""

import sys

from . import _native


def main() -> int:
    try:
        return _native.sweep_worker(sys.argv[1:])
    except KeyboardInterrupt:
        return 130
    except _native.InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
