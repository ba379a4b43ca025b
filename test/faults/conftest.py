"""Prints the fault table the fault-injection tests fill (msbs_testing.fault_table)."""
from msbs_testing.fault_table import ROWS


def pytest_terminal_summary(terminalreporter):
    if not ROWS:
        return
    w = terminalreporter
    w.section('fault injection')
    w.line(f'{"fault":<44} | {"detection time":<24} | {"reaction":<60} | data lost')
    for row in ROWS:
        w.line(f'{row[0]:<44} | {row[1]:<24} | {row[2]:<60} | {row[3]}')
