"""``python -m her_cosim`` is the ``her-cosim`` command."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
