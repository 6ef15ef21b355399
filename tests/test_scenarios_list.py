"""``neuroedge scenarios`` lists every built-in scenario with its whole description."""

import neuroedge as ne
from neuroedge.cli.main import main


def test_every_description_is_printed_whole(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    names = ne.builtin_names()
    starts = [line.split()[0] for line in out.splitlines() if line and not line[0].isspace()]
    assert starts == list(names)  # one entry per scenario, in order
    # each entry's text, continuation lines joined, is the description word for word
    flat = " ".join(out.split())
    for i, name in enumerate(names):
        desc = " ".join(ne.load_scenario(name).description.split())
        assert f"{name} {desc}" in flat, name
        nxt = names[i + 1] if i + 1 < len(names) else None
        if nxt:  # and nothing else comes between it and the next name
            assert f"{name} {desc} {nxt} " in flat, name
