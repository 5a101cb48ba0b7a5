"""Figures of a solved plan directory."""
