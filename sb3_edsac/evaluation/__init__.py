"""Driving-behaviour evaluation (issue 7)."""
