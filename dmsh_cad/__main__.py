import sys

try:
    from .cli import main
except KeyboardInterrupt:  # an interrupt while the modules load: no traceback, as in main()
    sys.stderr.write("dmsh_cad: interrupted\n")
    sys.exit(130)

sys.exit(main())
