import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / 'hardware'))

#: rows of the fault table: (fault, detection time, reaction, data lost)
ROWS: list[tuple[str, str, str, str]] = []


def pytest_terminal_summary(terminalreporter):
    if not ROWS:
        return
    w = terminalreporter
    w.section('fault injection')
    w.line(f'{"fault":<44} | {"detection time":<24} | {"reaction":<60} | data lost')
    for row in ROWS:
        w.line(f'{row[0]:<44} | {row[1]:<24} | {row[2]:<60} | {row[3]}')
