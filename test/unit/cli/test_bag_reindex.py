"""`softarm bag-reindex`: an interrupted recording becomes a bag every reader opens."""

from __future__ import annotations

from pathlib import Path

from helpers import bad_bags
from softarm_control.bags.storage import BagReader
from softarm_control.cli.main import main


def test_reindex_recovers_a_killed_recording_and_says_what_it_found(tmp_path: Path, capsys):
    bag = bad_bags.killed_recording(tmp_path / 'rec', 'sqlite3', split_s=1.0)
    assert main(['bag-reindex', str(bag)]) == 0
    out = capsys.readouterr().out
    assert 'interrupted recording recovered, 7 messages: joint_states (7)' in out
    with BagReader(bag) as reader:          # no recovery needed any more
        assert reader.message_count == 7
    assert main(['bag-reindex', str(bag)]) == 0
    assert 'metadata rewritten, 7 messages' in capsys.readouterr().out


def test_reindex_of_something_else_is_a_one_line_error(tmp_path: Path, capsys):
    (tmp_path / 'empty').mkdir()
    assert main(['bag-reindex', str(tmp_path / 'empty')]) == 1
    err = capsys.readouterr().err
    assert err.startswith('softarm bag-reindex: error: ') and 'no .db3 or .mcap' in err
    assert main(['bag-reindex', str(tmp_path / 'missing')]) == 1
    assert 'not a bag folder' in capsys.readouterr().err
