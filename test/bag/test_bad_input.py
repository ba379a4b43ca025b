"""Bad input to info/play: one line naming the file and the problem, exit code 2, the input never modified."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from msbs_testing.bagtools import run_cli, snapshot


def truncate(path: Path, fraction: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * fraction)])


def damage(kind: str, session, tmp: Path) -> tuple[Path, str, str]:
    """A damaged copy of a recorded bag: (path to give, file the message must name, words it must contain)."""
    if kind == 'missing':
        return tmp / 'nope', str(tmp / 'nope'), 'no such file'
    if kind == 'empty_dir':
        (tmp / 'empty').mkdir()
        return tmp / 'empty', str(tmp / 'empty'), 'no metadata.yaml'
    if kind == 'text_file':
        (tmp / 'notes.txt').write_text('hello\n')
        return tmp / 'notes.txt', str(tmp / 'notes.txt'), 'not a bag'
    src = session.bags['B' if 'db3' in kind else 'A']
    bag = tmp / src.name
    shutil.copytree(src, bag)
    storage = next(p for p in bag.iterdir() if p.suffix in ('.mcap', '.db3'))
    meta = bag / 'metadata.yaml'
    if kind == 'truncated_metadata':
        truncate(meta, 0.3)
        return bag, str(meta), ''
    if kind in ('truncated_mcap', 'truncated_db3'):
        truncate(storage)
        return bag, str(storage), 'truncated'
    if kind == 'garbage_mcap':
        storage.write_bytes(b'this is not an mcap file at all' * 10)
        return bag, str(storage), 'not an MCAP file'
    if kind == 'alias_metadata':
        meta.write_text(meta.read_text() + 'a: &a [1, 2]\nb: [*a, *a, *a]\n')
        return bag, str(meta), 'aliases'
    if kind == 'deep_metadata':
        meta.write_text('rosbag2_bagfile_information: ' + '[' * 5000 + ']' * 5000 + '\n')
        return bag, str(meta), 'nested too deeply'
    if kind == 'unknown_type':
        meta.write_text(meta.read_text().replace('std_msgs/msg/String', 'nope_msgs/msg/Nope'))
        return bag, str(meta), 'unknown message type'
    raise AssertionError(kind)


KINDS = ['missing', 'empty_dir', 'text_file', 'truncated_metadata', 'truncated_mcap', 'truncated_db3',
         'garbage_mcap', 'alias_metadata', 'deep_metadata', 'unknown_type']


@pytest.mark.parametrize('verb', ['info', 'play', 'export', 'analyze', 'reindex'])
@pytest.mark.parametrize('kind', KINDS)
def test_bad_input_is_one_line_exit_2_and_untouched(session, tmp_path, verb, kind):
    if kind == 'unknown_type' and verb != 'play':
        pytest.skip('only play needs the message type (test_info_counts_a_bag_with_unknown_types)')
    if verb == 'reindex' and kind not in ('missing', 'text_file', 'garbage_mcap'):
        pytest.skip('reindex repairs what the other kinds damage (test_damage, test_record)')
    path, named, words = damage(kind, session, tmp_path)
    before = snapshot(path) if path.exists() else None
    code, out, err = run_cli('bag', verb, str(path))
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert named in lines[0] and words in lines[0], lines[0]
    assert 'Traceback' not in err
    assert (snapshot(path) if path.exists() else None) == before


def test_play_names_a_topic_that_is_not_in_the_bag(session):
    code, _, err = run_cli('bag', 'play', str(session.bags['A']), '--topics', '/not/there')
    assert code == 2 and '/not/there' in err and str(session.bags['A']) in err


def test_info_counts_a_bag_with_unknown_types(session, tmp_path):
    path, _, _ = damage('unknown_type', session, tmp_path)
    before = snapshot(path)
    code, out, err = run_cli('bag', 'info', str(path))
    assert code == 0, err
    assert f'Type: nope_msgs/msg/Nope | Count: {session.sent["/t/str"]}' in out
    assert snapshot(path) == before
