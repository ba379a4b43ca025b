"""Tests: bag."""
