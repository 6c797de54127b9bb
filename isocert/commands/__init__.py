"""The bodies of the ``isocert`` commands, one module per command (or small family), and
what they share (:mod:`isocert.commands.common`: consoles, exit codes, error handling, output
folders; :mod:`isocert.commands.cli_args`: option validators). :mod:`isocert.cli` holds the
typer app and registers them; nothing here imports :mod:`isocert.cli`."""
