"""Command-line front-ends (layer 4): ``rheosph run``, ``rheosph scenes``.

Entry point: :func:`rheosph.cli.main.main` (console script ``rheosph``). This package
module imports nothing, so ``python -m rheosph.cli.main`` runs cleanly.
"""
