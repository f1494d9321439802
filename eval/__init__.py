"""locobench.eval: scenarios, metrics, the episode runner, sweeps, reports and the CLI."""
