"""Test-wide settings: figures are drawn off-screen (library code never picks a backend)."""

import matplotlib

matplotlib.use("Agg")
