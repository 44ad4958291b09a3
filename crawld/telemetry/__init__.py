"""What the daemon shows and a run leaves behind: the Rerun stream and its blueprint, the run
summary, and the report's figures."""
