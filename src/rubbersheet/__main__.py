"""``python -m rubbersheet``: the same as the ``rubbersheet`` command."""

from .cli import main

if __name__ == "__main__":  # not when a spawned process (rubbersheet compile's) imports it again
    main()
