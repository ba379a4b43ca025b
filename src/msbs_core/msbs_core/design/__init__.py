"""Design studies: what a rig can do and what it costs (``msbs design``), sweeps and tolerances."""
