"""The link between the daemon and a bridge: the binary wire format and the zenoh sessions."""
