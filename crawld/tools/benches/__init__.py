"""`crawld bench ...`: each benchmark measures against a baseline taken in the same run."""
