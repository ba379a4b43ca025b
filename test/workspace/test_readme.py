"""The README says what the code does: its interface table is the one ``python -m msbs_ros.topics`` generates."""
from __future__ import annotations

from pathlib import Path

from msbs_ros.topics import markdown_table

README = Path(__file__).resolve().parents[2] / 'README.md'


def test_the_readmes_interface_table_is_the_generated_one():
    lines = README.read_text().split('\n')
    start = next(i for i, line in enumerate(lines) if line.startswith('| topic | type | publisher'))
    end = next(i for i in range(start, len(lines)) if not lines[i].startswith('|'))
    generated = markdown_table().rstrip('\n').split('\n')
    stale = [f'README line {start + 1 + i}: {have[:80]!r} ... ; generated: {want[:80]!r} ...'
             for i, (have, want) in enumerate(zip(lines[start:end], generated, strict=False)) if have != want]
    assert end - start == len(generated) and not stale, (
        f'README.md: the interface table differs from `python -m msbs_ros.topics` ({end - start} rows vs '
        f'{len(generated)}): {stale[:3]}; regenerate it')
