"""Tooling run as ``vfl`` subcommands: the speed benchmark (``vfl bench``), the long soak run
(``vfl soak``), the README's generated sections (``vfl readme``), the RLlib throughput runs
(``vfl rllib-throughput``) and the per-step profile (``vfl profile``)."""
