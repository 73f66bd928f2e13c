"""``python -m her_cosim`` is the ``her-cosim`` command."""

from .cli import main

raise SystemExit(main())
