"""``python -m samuel``: the ``samuel`` command, with the current folder importable (a
``gym:MODULE:ENV_ID`` whose module lies here). Guarded: spawned workers import this
module again, as ``__mp_main__``, and must not run the command."""

if __name__ == "__main__":
    from samuel.cli import main

    raise SystemExit(main())
