"""``python -m par4_pino``: the ``par4`` command line."""

from par4_pino.cli import main

raise SystemExit(main())
