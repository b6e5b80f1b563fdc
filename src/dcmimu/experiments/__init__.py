"""Error metrics, the demo and plots (matplotlib is imported lazily, only here)."""
