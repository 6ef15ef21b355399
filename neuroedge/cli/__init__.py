"""The command line."""

#: every command's ``--set`` help
SET_HELP = "override a scenario key: KEY=VALUE (VALUE none: the key's default)"
#: every scenario-running command's ``--reading`` help
READING_HELP = ("text (the seed as written; default) or figures (the reading that reproduces "
                "the seed's figures: the teacher every step, the plant holding the end-of-step "
                "u_hat; see docs/readings.md); --set wins over it")
