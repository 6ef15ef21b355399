"""The command line."""

#: every command's ``--set`` help
SET_HELP = "override a scenario key: KEY=VALUE (VALUE none: the key's default)"
