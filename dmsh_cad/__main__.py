import sys

from . import _interrupt

_interrupt.install()
try:
    from .cli import main
except BaseException as exc:  # an interrupt while the modules load: no traceback, as in main()
    if isinstance(exc, KeyboardInterrupt) or _interrupt.received():
        sys.stderr.write("dmsh_cad: interrupted\n")
        sys.exit(130)
    raise

sys.exit(main())
