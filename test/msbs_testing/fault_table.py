"""Rows of the fault table the fault-injection tests fill and test/faults/conftest.py prints at the end."""
from __future__ import annotations

#: (fault, detection time, reaction, data lost)
ROWS: list[tuple[str, str, str, str]] = []
