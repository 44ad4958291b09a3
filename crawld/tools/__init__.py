"""The `crawld` command line and what it runs besides the daemon: ctl, sim, sweep, evaluate,
the CPG tool, the fleet view, the ACL generator and the benches."""
