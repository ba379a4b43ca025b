"""Shared helpers of the test suite (importable because test/pytest.ini puts test/ on the path)."""
