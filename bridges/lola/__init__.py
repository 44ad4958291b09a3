"""NAO V6 through LoLA's unix socket, with the virtual LoLA that stands in for one."""
