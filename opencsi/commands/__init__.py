"""The command line: :mod:`~opencsi.commands.cli` (``opencsi``, the entry point) and one module per
subcommand with ``add_arguments(parser)`` (light: no heavy imports) and ``run(args) -> int``.

The top layer: a command parses its arguments, calls the library and prints; it may import anything of
the package, and nothing imports it.
"""
