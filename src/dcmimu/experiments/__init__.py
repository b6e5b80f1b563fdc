"""Error metrics, the BROAD benchmark, tuning, sensor timing, the paper's experiments, the demo and plots
(matplotlib is imported lazily, only here)."""
