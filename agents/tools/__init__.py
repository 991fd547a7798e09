"""Tooling run as ``vfl`` subcommands: the speed benchmark (``vfl bench``), the long soak run
(``vfl soak``), the README's generated sections (``vfl readme``), the RLlib throughput runs
(``vfl rllib-throughput``), the per-step profile (``vfl profile``) and the import graph of
docs/architecture.md (``vfl architecture``)."""
