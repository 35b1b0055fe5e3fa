"""Shared helpers for the infrastructure tests (not a test module)."""
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / 'ros2_ws' / 'src'
PACKAGES = ('iasbrr_interfaces', 'iasbrr_sim', 'formation_leader', 'obstacle_field', 'iasbrr_control', 'iasbrr_bringup')
