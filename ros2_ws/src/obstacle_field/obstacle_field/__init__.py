"""Obstacle potential field."""
